"""The one dispatcher: which storage path a run takes (MPI included), and the memory model the guard uses."""

import logging

import pytest

import cpsph
from cpsph.discretise.particles import layout_size, make_particles
from cpsph.errors import CaseError
from cpsph.runner.guards import guard_memory
from cpsph.system import BASE_BYTES, choose_path, make_system, memory_bytes


@pytest.mark.parametrize(
    "overrides, ranks, path",
    [
        (dict(n=13), 1, "stencil"),  # 4R + 1 = 13 at h = 1.1 d0: every class occurs
        (dict(n=12), 1, "general"),
        (dict(n=21, jitter=0.1), 1, "general"),
        (dict(n=21, sigma=0.1), 1, "general"),
        (dict(n=21), 2, "general"),  # MPI always takes the general path
        (dict(n=21, path="general"), 1, "general"),
        (dict(n=9, path="stencil"), 1, "stencil"),  # asked for: honoured on any lattice
    ],
)
def test_choose_path(overrides, ranks, path):
    case = cpsph.load_case("dirichlet-constant", **overrides)
    assert choose_path(case, layout_size(case)[2], ranks).path == path


@pytest.mark.parametrize(
    "overrides, ranks", [(dict(n=21, path="stencil", sigma=0.1), 1), (dict(n=21, path="stencil"), 2)]
)
def test_stencil_refused_where_it_cannot_run(overrides, ranks):
    case = cpsph.load_case("dirichlet-constant", **overrides)
    with pytest.raises(CaseError, match="run.path"):
        choose_path(case, layout_size(case)[2], ranks)
    cyl = cpsph.load_case("cylinder-mixed", n=11, path="stencil")
    with pytest.raises(CaseError, match="run.path"):
        choose_path(cyl, layout_size(cyl)[2])


@pytest.mark.parametrize("name", cpsph.builtin_names())
@pytest.mark.parametrize("n", [9, 15])
def test_the_system_built_is_the_path_chosen(name, n):
    if name == "three-layer-wall":  # a 0.3 x 0.05 m strip: n - 1 a multiple of 6
        n = {9: 7, 15: 13}[n]
    case = cpsph.load_case(name, n=n)
    particles = make_particles(case)
    N, _, shape = layout_size(case)
    assert shape == particles.lattice_shape
    if case.domain.shape == "box":
        assert N == particles.N  # exact for boxes (the cylinder's is an estimate)
    else:
        assert abs(N - particles.N) < 0.1 * particles.N
    system = make_system(case, particles)
    assert system.path == choose_path(case, shape).path


def test_memory_model_under_mpi_is_the_general_paths():
    case = cpsph.load_case("dirichlet-constant", n=301)
    N, serial, choice = memory_bytes(case, 1)
    assert choice.path == "stencil" and (serial - BASE_BYTES) / N < 250
    N, two, choice = memory_bytes(case, 2)
    assert choice.path == "general" and 5e3 < (two - 2 * BASE_BYTES) / N < 1e4  # about 6 kB a particle + halo


def test_memory_guard_names_a_smaller_n_or_more_ranks():
    case = cpsph.load_case("dirichlet-constant", n=301)
    guard_memory(case, 1, available=24 * 2**30)  # the stencil path fits in 24 GB
    with pytest.raises(CaseError, match=r"particles.n: .* general path .* use n <= \d+, or more MPI ranks"):
        guard_memory(case, 2, available=24 * 2**30)


def test_log_lines_are_rank_stamped_and_other_ranks_only_warn(capsys):
    from cpsph.runner.control import configure_logging

    log = logging.getLogger("cpsph")
    try:
        configure_logging(rank=1, ranks=2)
        log.info("hidden")
        log.warning("shown")
        configure_logging(rank=0, ranks=2)
        log.info("from rank 0")
        err = capsys.readouterr().err.splitlines()
        assert err == ["cpsph[rank 1]: shown", "cpsph: from rank 0"]
    finally:
        for h in list(log.handlers):
            log.removeHandler(h)
