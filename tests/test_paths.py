"""heli_cosim.paths: a leaf module, the one home of the package's paths."""

import ast
from pathlib import Path

import pytest

from heli_cosim import build, paths
from heli_cosim.names import FMI_VERSIONS


def test_paths_imports_nothing_of_the_package():
    tree = ast.parse(Path(paths.__file__).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0 and not (node.module or "").startswith("heli_cosim"), node.module
        elif isinstance(node, ast.Import):
            assert all(not a.name.startswith("heli_cosim") for a in node.names)


def test_every_fmi_version_has_a_build_subfolder(tmp_path):
    assert tuple(paths.VERSION_SUBFOLDERS) == FMI_VERSIONS
    assert paths.version_dir(tmp_path, 2) == tmp_path
    assert paths.version_dir(tmp_path, 3) == tmp_path / paths.FMI3_DIR
    with pytest.raises(ValueError, match="must be 2 or 3"):
        paths.version_dir(tmp_path, 4)


def test_build_still_offers_the_paths():
    for name in ("CHECKOUT", "DEFAULT_BUILD_DIR", "REPO_ROOT", "SCENARIO_ROOT", "SOURCE_ROOT", "version_dir"):
        assert getattr(build, name) is getattr(paths, name), name


def test_a_checkout_finds_its_sources_and_scenarios():
    assert (paths.SOURCE_ROOT / "controller" / "heli_nn_law.py").is_file()
    assert (paths.SCENARIO_ROOT / "paper_case1.toml").is_file()
    if paths.CHECKOUT:
        assert paths.DEFAULT_BUILD_DIR == paths.REPO_ROOT / "build" and paths.DOCS_ROOT.is_dir()
