"""The shared model definition and model file (numpy + PyYAML only)."""

from .definition import (
    ACTION_STATES,
    ALIGNED,
    BIN_VALUES,
    N_BINS,
    NOT_ALIGNED,
    O_DBN_CPDS,
    O_DBN_EDGES,
    R_DBN_CPDS,
    R_DBN_EDGES,
    SECTIONS,
    UNYIELD,
    VARIABLES,
    YIELD,
    CPDSpec,
)
from .discretize import likert_to_bin, likert_to_bins
from .model_file import ModelFileError, WBTModel, load_model, model_from_dict, random_model, save_model

__all__ = [
    "ACTION_STATES",
    "ALIGNED",
    "BIN_VALUES",
    "N_BINS",
    "NOT_ALIGNED",
    "O_DBN_CPDS",
    "O_DBN_EDGES",
    "R_DBN_CPDS",
    "R_DBN_EDGES",
    "SECTIONS",
    "UNYIELD",
    "VARIABLES",
    "YIELD",
    "CPDSpec",
    "likert_to_bin",
    "likert_to_bins",
    "ModelFileError",
    "WBTModel",
    "load_model",
    "model_from_dict",
    "random_model",
    "save_model",
]
