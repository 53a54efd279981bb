"""``run.method = "auto"`` (cpsph.problem.recommend): the scheme measured best on such parts."""

import json
import subprocess
import sys

import pytest

import cpsph
from cpsph.problem.case import from_dict
from cpsph.problem.recommend import CONSERVATIVE_MAX, estimated_count

SPHERE_PART = {"shape": "union", "parts": {"ball": {"shape": "sphere", "centre": [0, 0, 0], "radius": 1.0}}}


def case(domain=None, n=13, **run):
    doc = {"particles": {"n": n}, "boundary": {"default": {"type": "neumann"}}, "run": {"method": "auto", **run}}
    if domain is not None:
        doc["domain"] = domain
    return doc


def test_a_box_lattice_of_one_constant_k_takes_the_conservative_cells():
    """The two-point fluxes (cpsph.discretise.cell_fluxes): half taylor2's error in half its time on
    dirichlet-constant at n = 41 (docs/method.md 8b)."""
    assert from_dict(case()).method == "conservative"
    doc = case()
    doc["material"] = {"k": ["3", "1", "1"]}  # a constant diagonal tensor: the cells too, at any size
    doc["particles"] = {"n": 61}
    assert from_dict(doc).method == "conservative"


def test_a_box_otherwise_and_the_cylinder_take_taylor2():
    assert cpsph.load_case("dirichlet-variable", method="auto").method == "conservative"  # k varies: the cells
    assert from_dict({**case(), "particles": {"n": 13, "jitter": 0.1}}).method == "taylor2"
    assert from_dict(case(path="stencil")).method == "taylor2"  # the cells live on the general path
    assert cpsph.load_case("cylinder-mixed", method="auto").method == "taylor2"


def test_a_part_takes_the_conservative_scheme_while_its_set_up_is_affordable():
    small = from_dict(case(SPHERE_PART, n=21))
    assert small.method == "conservative" and estimated_count(small) <= CONSERVATIVE_MAX
    large = from_dict(case(SPHERE_PART, n=61))
    assert estimated_count(large) > CONSERVATIVE_MAX and large.method == "taylor2"


def test_materials_and_a_tensor_take_the_conservative_scheme():
    doc = case()
    doc["material"] = {"k": "1", "core": {"where": "x < 0.5", "k": "10"}}
    assert from_dict(doc).method == "conservative"
    doc = case()
    doc["material"] = {"k": ["3", "1", "1 + x"]}
    assert from_dict(doc).method == "conservative"
    doc["particles"] = {"n": 61}  # 226,981 particles: the two-pass scheme that takes a tensor
    assert from_dict(doc).method == "cpsph"


def test_material_boxes_above_the_cap_take_the_cells():
    """Above CONSERVATIVE_MAX the least-norm weights' set-up is too long; on material boxes of constant k the
    cells (conservative, seconds) are taken instead of taylor2 (which loses a third of notebook 08's heat)."""
    doc = case(n=21)
    doc["material"] = {"k": "1", "core": {"box": [[0.2, 0.2, 0.2], [0.6, 0.6, 0.6]], "k": "50"}}
    small = from_dict(doc)
    assert (small.method, small.weights) == ("conservative", "auto")  # the least-norm weights
    doc["particles"] = {"n": 41}
    large = from_dict(doc)
    assert estimated_count(large) > CONSERVATIVE_MAX and (large.method, large.weights) == ("conservative", "cells")
    doc["material"]["core"] = {"where": "x < 0.5", "k": "50"}  # a where region: not the cells' (taylor2)
    assert from_dict(doc).method == "taylor2"


def test_the_blend_takes_the_paper_s_scheme():
    assert from_dict(case(sigma=0.1)).method == "cpsph"


def test_the_command_line_runs_auto_and_says_which_scheme():
    proc = subprocess.run(
        [sys.executable, "-m", "cpsph", "run", "dirichlet-constant", "--n", "9", "--t-end", "0.01", "--method", "auto",
         "--json"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert json.dumps(summary).count('"conservative"') >= 1


@pytest.mark.parametrize("bad", ["fast", 3])
def test_an_unknown_method_is_refused_naming_auto_among_the_choices(bad):
    with pytest.raises(cpsph.CaseError) as err:
        from_dict(case(method=bad))
    assert err.value.field == "run.method" and "auto" in str(err.value)
