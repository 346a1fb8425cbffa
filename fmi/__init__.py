"""A runtime for FMI 2.0 Model-Exchange FMUs: it knows FMI, not any particular model."""

from towcable.fmi.instance import FMUDiscard, FMUError, FMUFactory, FMUInstance, Jacobian, model_description

__all__ = ["FMUDiscard", "FMUError", "FMUFactory", "FMUInstance", "Jacobian", "model_description"]
