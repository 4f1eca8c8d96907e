"""psrab: policy search with redundant action bias for a 7-DoF Franka Panda in MuJoCo."""
