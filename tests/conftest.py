"""Shared helpers for the tests: run a model given as YAML text."""
import textwrap

import pytest

from rattle.core.model import load_model
from rattle.core.run import simulate


def model_from(text, overrides=(), filename="test.yaml"):
    """A checked model from YAML text (dedented)."""
    return load_model(text=textwrap.dedent(text), overrides=overrides, filename=filename)


def run_text(text, overrides=(), out=None, **kw):
    """Load and simulate a model given as YAML text; returns the in-memory RunResult."""
    return simulate(model_from(text, overrides), out=out, **kw)


@pytest.fixture
def run_yaml():
    return run_text
