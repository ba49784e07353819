"""The project's import graph, read from the code: no cycle between modules, no import inside a
function except to defer a heavy optional library, the trainer's subpackages layered as
docs/architecture.md draws them, and that drawing the one the code gives."""

from __future__ import annotations

import pytest

from import_graph import (HEAVY, cycles, deferring_imports, drawn_in_doc, edges, heavy_libraries, mermaid,
                          package_graph, project_modules)


@pytest.fixture(scope="module")
def modules():
    return project_modules()


def test_no_module_imports_itself_back(modules):
    found = cycles(edges(modules))
    assert not found, "import cycles (break them by moving what is shared to where it belongs):\n" + "\n".join(
        " <-> ".join(c) for c in found)


def test_no_package_imports_itself_back(modules):
    found = cycles(package_graph(modules))
    assert not found, "package cycles:\n" + "\n".join(" <-> ".join(c) for c in found)


def test_a_function_imports_a_project_module_only_to_defer_a_heavy_library(modules):
    bad = deferring_imports(modules)
    assert not bad, (f"these defer none of {', '.join(sorted(HEAVY))}; import them at module level:\n"
                     + "\n".join(bad))


def test_the_graph_reader_sees_function_local_and_type_checking_imports(tmp_path, monkeypatch):
    package = tmp_path / "trainer"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from trainer import c\n"
                                  "def f():\n    from trainer.b import g\n    import torch\n")
    (package / "b.py").write_text("import torch\nfrom . import a\n")
    (package / "c.py").write_text("from trainer.a import f\n")
    monkeypatch.setattr("import_graph.ROOT", tmp_path)
    monkeypatch.setattr("import_graph.PACKAGES", ("trainer",))
    found = project_modules()
    graph = edges(found)
    assert graph["trainer.a"] == {"trainer.b"} and graph["trainer.b"] == {"trainer.a"}  # TYPE_CHECKING is no edge
    assert cycles(graph) == [["trainer.a", "trainer.b"]]
    assert deferring_imports(found) == []  # trainer.b pulls torch, which trainer.a does not load at module level
    (package / "b.py").write_text("from . import a\n")
    assert deferring_imports(project_modules()) == ["trainer/a.py:5 imports trainer.b inside a function"]


def test_the_command_line_loads_no_heavy_library_to_build_its_parser(modules):
    """``hddpg --help`` imports every subcommand's and every bench's module: they stay light."""
    from hddpg.cli import BENCHES, SUBCOMMANDS

    heavy = {module: sorted(heavy_libraries(modules, module)) for _, module, _ in SUBCOMMANDS + BENCHES}
    assert not {m: h for m, h in heavy.items() if h}, f"loaded to build the parser: {heavy}"


LAYERS = ["trainer.cli", "trainer.training", "trainer.evaluation", "trainer.algos", "trainer.hierarchy",
          "trainer.runtime", "trainer.worlds", "trainer.learning"]
"""The trainer's subpackages, each importing only those after it (and trainer.config)."""


def test_the_trainer_is_layered(modules):
    graph = package_graph(modules)
    for i, layer in enumerate(LAYERS):
        upward = {p for p in graph.get(layer, set()) if p in LAYERS[:i]}
        assert not upward, f"{layer} imports {', '.join(sorted(upward))}, which sit above it"


def test_the_architecture_doc_draws_the_graph_the_code_has(modules):
    drawn = drawn_in_doc()
    assert drawn is not None, "docs/architecture.md lost its generated import graph"
    assert drawn == mermaid(package_graph(modules)), (
        "the import graph changed: run 'python tests/import_graph.py --write' to redraw it in docs/architecture.md")
