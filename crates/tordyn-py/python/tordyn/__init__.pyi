from ._tordyn import (
    InputError as InputError,
    Model as Model,
    ModelError as ModelError,
    NumericalError as NumericalError,
    StateSpace as StateSpace,
    TordynError as TordynError,
)
