"""A plugin for the tests that defines a block named like a built-in one (inertia)."""
from rattle.blocks.bodies import Inertia


class MyInertia(Inertia):
    name = "inertia"
    summary = "an inertia that replaces the built-in one"
