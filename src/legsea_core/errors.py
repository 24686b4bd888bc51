"""Error type of the core model."""


class ParameterError(ValueError):
    """A parameter is unknown, of the wrong type or outside its valid range.

    The message names the parameter, what was expected and what was given.
    """
