"""The loader's error: a robot that cannot be loaded, named by the scenario key at fault."""


class ModelError(ValueError):
    """A robot that cannot be loaded; the message starts with the scenario key at fault."""
