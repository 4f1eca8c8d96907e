"""One agent per learning algorithm (:mod:`.td3`, :mod:`.es`), each with its train state and its serializer; the
training loop (:mod:`psrab.run.train`) sees them through :class:`.protocol.Learner`."""
