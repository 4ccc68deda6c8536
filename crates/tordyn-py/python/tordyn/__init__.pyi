from ._tordyn import (
    __version__ as __version__,
    InputError as InputError,
    Model as Model,
    ModelError as ModelError,
    NumericalError as NumericalError,
    StateSpace as StateSpace,
    TordynError as TordynError,
)
