"""The kernel numbering shared by the evaluation and the baselines (wbt_ros/engine/kernel_layout.py)."""

from __future__ import annotations

import numpy as np

from wbt_ros.engine import CompiledModel
from wbt_ros.engine.kernel_layout import (
    N_CONTEXT_KERNELS,
    N_KERNELS,
    context_kernel_ids,
    context_kernel_stack,
    kernel_ids,
    kernel_stack,
)
from wbt_ros.model import random_model
from wbt_ros.model.definition import alignment


def test_the_kernel_counts_follow_the_model_definition():
    # (2 actions x 2 alignments) stated + 2 not stated + 2 robot; not stated per 3 ip contexts
    assert (N_KERNELS, N_CONTEXT_KERNELS) == (8, 12)
    cm = CompiledModel.from_model(random_model(np.random.default_rng(0)))
    assert kernel_stack(cm).shape == (N_KERNELS, 36, 36)
    assert context_kernel_stack(cm).shape == (N_CONTEXT_KERNELS, 36, 36)


def test_every_event_context_picks_the_compiled_models_own_transition():
    cm = CompiledModel.from_model(random_model(np.random.default_rng(1)))
    stack, ctx_stack = kernel_stack(cm), context_kernel_stack(cm)
    for action in (0, 1):
        for intention in (0, 1):
            al = alignment(intention, action)
            [k] = kernel_ids(np.array([True]), np.array([action]), np.array([al]))
            np.testing.assert_array_equal(stack[k], cm.r_joint[action, al])
            for ip in range(3):
                [k] = context_kernel_ids(np.array([True]), np.array([action]), np.array([al]), np.array([ip]))
                np.testing.assert_array_equal(ctx_stack[k], cm.r_joint[action, al])
        [k] = kernel_ids(np.array([True]), np.array([action]), np.array([-1]))
        np.testing.assert_array_equal(stack[k], cm.r_joint_marg[action])
        for ip in range(3):
            [k] = context_kernel_ids(np.array([True]), np.array([action]), np.array([-1]), np.array([ip]))
            np.testing.assert_array_equal(ctx_stack[k], cm.r_joint_marg_by_context[ip, action])
        [k] = kernel_ids(np.array([False]), np.array([action]), np.array([-1]))
        np.testing.assert_array_equal(stack[k], cm.o_joint[action])
        [k] = context_kernel_ids(np.array([False]), np.array([action]), np.array([-1]), np.array([0]))
        np.testing.assert_array_equal(ctx_stack[k], cm.o_joint[action])
