"""The model's digest (the build cache's key): one per Model, computed once, and it tells models apart.

No tolerance: digests are equal or not."""

from __future__ import annotations

import dataclasses

import casadi as cs

from vscmg.model.build import build_model
from vscmg.model.scenario import load_scenario

from conftest import scenario_path


def _spacecraft(name="jitter_fully_coupled_gravity"):
    return load_scenario(scenario_path(name)).spacecraft


def test_the_digest_is_computed_once_per_model(monkeypatch):
    """Every Function is serialised once for the first digest and never again (a cache hit reads the
    digest three times; each read re-serialised every Function, about 80 ms on this model)."""
    model = build_model(_spacecraft())
    calls = []
    serialize = cs.Function.serialize

    def counting(self, *args):
        calls.append(self.name())
        return serialize(self, *args)

    monkeypatch.setattr(cs.Function, "serialize", counting)
    first = model.hash
    assert sorted(calls) == sorted(f.name() for f in model.functions.values())
    assert model.hash == model.hash == first and len(calls) == len(model.functions)


def test_the_digest_tells_models_apart():
    sc = _spacecraft()
    a, b = build_model(sc), build_model(sc)
    assert a.hash == b.hash  # the same spacecraft builds the same Functions
    heavier = dataclasses.replace(sc, hub=dataclasses.replace(sc.hub, mHub=sc.hub.mHub * 1.01))
    assert build_model(heavier).hash != a.hash  # a baked number differs
    assert build_model(_spacecraft("balanced_wheels")).hash != a.hash  # another shape
    fewer = dataclasses.replace(a, functions={k: v for k, v in a.functions.items() if k != "energy"})
    assert fewer.hash != a.hash  # a replaced Model digests its own Functions
