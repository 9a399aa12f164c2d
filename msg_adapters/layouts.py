"""Labelled layouts of the ``Float64MultiArray`` outputs.

Every dimension label is ``"<dimension>: <index names, comma-separated>"``, so a human
reading ``ros2 topic echo`` sees what each number is and a program can check it.  Data are
row-major with ``data_offset = 0`` (standard ``MultiArrayLayout`` strides).

=================  ==========================================  =============================
topic              dimensions                                  data
=================  ==========================================  =============================
expected_utility   ``action: unyield,yield`` (2)               EU of each scooter action
belief             ``variable: w,t,wO`` (3) x                  P(bin) of each variable;
                   ``bin: 0.0,0.2,0.4,0.6,0.8,1.0`` (6)        ``data[6 * row + bin]``
summary            ``field: mean_w,sd_w,mean_t,sd_t,mean_wO,   one scalar per field, so
                   sd_wO,p_intention_yield`` (7)               ``summary/data[i]`` plots as is
=================  ==========================================  =============================

Means and standard deviations are on [0, 1] (the bin values); probabilities on [0, 1].
"""

from __future__ import annotations

from wbt_ros.model.definition import ACTION_STATES, BIN_VALUES

#: (dimension name, index names) per dimension, outermost first.
EXPECTED_UTILITY_DIMS: tuple[tuple[str, tuple[str, ...]], ...] = (("action", ACTION_STATES),)
BELIEF_VARIABLES = ("w", "t", "wO")
BIN_LABELS = tuple(f"{v:.1f}" for v in BIN_VALUES)
BELIEF_DIMS: tuple[tuple[str, tuple[str, ...]], ...] = (("variable", BELIEF_VARIABLES), ("bin", BIN_LABELS))
SUMMARY_FIELDS = ("mean_w", "sd_w", "mean_t", "sd_t", "mean_wO", "sd_wO", "p_intention_yield")
SUMMARY_DIMS: tuple[tuple[str, tuple[str, ...]], ...] = (("field", SUMMARY_FIELDS),)


def dim_label(name: str, index_names: tuple[str, ...]) -> str:
    return f"{name}: {','.join(index_names)}"


def dims_spec(dims: tuple[tuple[str, tuple[str, ...]], ...]) -> list[tuple[str, int, int]]:
    """(label, size, stride) per dimension, as MultiArrayDimension wants them."""
    sizes = [len(names) for _, names in dims]
    out = []
    for k, (name, names) in enumerate(dims):
        stride = 1
        for s in sizes[k:]:
            stride *= s
        out.append((dim_label(name, names), len(names), stride))
    return out
