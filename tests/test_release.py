"""What a release needs besides the code: the licence, the citation metadata, the changelog, the sample output
quoted in the documentation, and a wheel that works on its own (installed into a fresh environment, without the
checkout)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest
import yaml

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
DIST_NAME = "euplotes-walker"
LARSON_DOI = "10.1016/j.cub.2022.07.034"
KEEP_A_CHANGELOG_SECTIONS = {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}
# Files that quote the output line of `walker mcts --depth 4 --steps 20` (checked against a real run, time apart).
# README.md belongs here as soon as it quotes the current line.
SAMPLE_LINE_FILES = ("README.md", "docs/pages/index.md", "docs/pages/getting-started.md")
SAMPLE_COMMAND = ("mcts", "--depth", "4", "--steps", "20")


def package_version() -> str:
    """``walker.__version__``, read from the source (the distribution's version is taken from it)."""
    text = (ROOT / "walker" / "__init__.py").read_text(encoding="utf-8")
    return re.search(r'^__version__\s*=\s*"([^"]+)"', text, re.M).group(1)


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


# -- metadata -------------------------------------------------------------------------------------------------

def test_distribution_name_and_entry_point():
    project = pyproject()["project"]
    assert project["name"] == DIST_NAME
    assert project["scripts"] == {"walker": "gait_search.entry_point:main"}
    assert project["license"] == "MIT" and "LICENSE" in project["license-files"]
    docs = " ".join(project["optional-dependencies"]["docs"])
    for package in ("mkdocs", "mkdocs-material", "mkdocstrings-python"):
        assert re.search(rf"\b{package}>=", docs), package


def test_license_is_mit():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n")
    assert re.search(r"^Copyright \(c\) 20\d\d(?:[–-]20\d\d)? the walker developers$", text, re.M)
    normalised = " ".join(text.split())
    assert "Permission is hereby granted, free of charge, to any person obtaining a copy" in normalised
    assert 'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND' in normalised


def test_citation_cff():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    for key in ("cff-version", "message", "title", "authors"):  # required by CFF 1.2
        assert cff.get(key), key
    assert str(cff["cff-version"]) == "1.2.0"
    assert all(a.get("name") or a.get("family-names") for a in cff["authors"])
    assert str(cff["version"]) == package_version()
    assert cff["license"] == "MIT"
    refs = cff["references"]
    larson = [r for r in refs if r.get("doi") == LARSON_DOI]
    assert len(larson) == 1 and larson[0]["type"] == "article" and larson[0]["year"] == 2022
    assert [a["family-names"] for a in larson[0]["authors"]] == ["Larson", "Garbus", "Pollack", "Marshall"]
    assert larson[0]["journal"] == "Current Biology"
    study = [r for r in refs if "Gait for a Unicellular Walker" in r["title"]]
    assert len(study) == 1 and study[0]["authors"][0]["family-names"] == "Carson" and study[0]["year"] == 2024
    for ref in refs:  # required keys of a reference in CFF 1.2
        assert ref.get("type") and ref.get("title") and ref.get("authors"), ref
    try:  # the full schema, where the validator is installed (it is not a test dependency)
        from cffconvert.cli.create_citation import create_citation
    except ImportError:
        return
    create_citation(str(ROOT / "CITATION.cff"), None).validate()


def test_changelog_keeps_a_changelog():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert text.startswith("# Changelog\n")
    assert "keepachangelog.com" in text
    releases = re.findall(r"^## \[([^\]]+)\](?: - (\d{4}-\d{2}-\d{2}))?$", text, re.M)
    names = [name for name, _ in releases]
    assert names[0] == "Unreleased" or names[0] == package_version(), names
    assert package_version() in names and "0.1.0" in names and "0.2.0" in names
    versions = [tuple(map(int, n.split("."))) for n in names if n != "Unreleased"]
    assert versions == sorted(versions, reverse=True), "newest first"
    assert all(date for name, date in releases if name != "Unreleased"), "every release has its date"
    sections = set(re.findall(r"^### (.+)$", text, re.M))
    assert sections and sections <= KEEP_A_CHANGELOG_SECTIONS, sections
    assert len(re.findall(r"^## ", text, re.M)) == len(releases), "every second-level heading is a release"


@pytest.mark.slow
def test_sample_output_line_matches_a_real_run(tmp_path):
    """The quoted line of ``walker mcts --depth 4 --steps 20`` is what the command prints, apart from the time
    (run without --out in an empty folder, so the folder name it prints is the default one too)."""
    run = subprocess.run([sys.executable, "-c", "import sys; from gait_search.cli import main; sys.exit(main())",
                          *SAMPLE_COMMAND, "--no-animation"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert run.returncode == 0, run.stderr
    printed = run.stdout.strip().splitlines()[-1]

    def masked(line: str) -> str:
        return re.sub(r"search \d+(?:\.\d+)? (?:ms|s)\b", "search <time>", line.strip())

    assert masked(printed) != printed, printed
    for name in SAMPLE_LINE_FILES:
        quoted = [line for line in (ROOT / name).read_text(encoding="utf-8").splitlines()
                  if line.startswith("mcts: 20 steps")]
        assert quoted, f"{name} quotes no sample line"
        for line in quoted:
            assert masked(line) == masked(printed), (name, line, printed)


# -- the wheel ------------------------------------------------------------------------------------------------

def _data_files() -> set[str]:
    """Every file of the import packages that is not Python source: what the wheel must carry besides code."""
    found = set()
    for package in ("walker", "gait_search"):
        for path in (ROOT / package).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".py", ".pyc"):
                found.add(path.relative_to(ROOT).as_posix())
    return found


@pytest.fixture(scope="module")
def dists(tmp_path_factory) -> dict[str, Path]:
    """``python -m build`` on a copy of the project (the checkout gets no build/ or egg-info): the sdist, and
    the wheel that `build` makes from that sdist (so the sdist is proven complete too)."""
    import shutil

    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    for package in ("walker", "gait_search"):
        shutil.copytree(ROOT / package, src / package, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = tmp_path_factory.mktemp("dist")
    run = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(out), str(src)],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-4000:]
    wheels, sdists = sorted(out.glob("*.whl")), sorted(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, sorted(p.name for p in out.iterdir())
    return {"wheel": wheels[0], "sdist": sdists[0]}


@pytest.mark.slow
def test_wheel_and_sdist_contents(dists):
    version = package_version()
    stem = DIST_NAME.replace("-", "_")
    assert dists["wheel"].name == f"{stem}-{version}-py3-none-any.whl"
    assert dists["sdist"].name == f"{stem}-{version}.tar.gz"
    with zipfile.ZipFile(dists["wheel"]) as whl:
        names = set(whl.namelist())
        info = f"{stem}-{version}.dist-info"
        metadata = whl.read(f"{info}/METADATA").decode()
        entry_points = whl.read(f"{info}/entry_points.txt").decode()
    assert f"Name: {DIST_NAME}\n" in metadata and f"Version: {version}\n" in metadata
    assert "License-Expression: MIT" in metadata
    assert re.search(r"^walker\s*=\s*gait_search\.entry_point:main$", entry_points, re.M)
    assert f"{info}/licenses/LICENSE" in names
    data = _data_files()
    assert "walker/data/larson14.txt" in data and any(n.endswith(".npz") for n in data)
    assert data <= names, sorted(data - names)
    assert not {n for n in names if n.startswith(("tests/", "docs/", "benchmarks/", "notebooks/"))}
    with tarfile.open(dists["sdist"]) as sdist:
        members = {m.name.split("/", 1)[1] for m in sdist.getmembers() if "/" in m.name}
    assert {"LICENSE", "pyproject.toml", "README.md"} <= members
    assert data <= members, sorted(data - members)


@pytest.mark.slow
def test_wheel_works_in_a_fresh_environment(dists, tmp_path):
    """Installed with no -e into a new venv, the package runs from the venv alone: its layout, its value
    network and its other data files are inside."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=300)
    bindir = venv / ("Scripts" if os.name == "nt" else "bin")
    python = bindir / "python"
    install = subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "--ignore-installed",
                              "--disable-pip-version-check", str(dists["wheel"])],
                             capture_output=True, text=True, timeout=600)
    assert install.returncode == 0, install.stdout + install.stderr
    work = tmp_path / "work"  # not the checkout: nothing may be imported from it
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"

    def run(*argv: str, timeout: float = 600) -> str:
        done = subprocess.run(list(argv), cwd=work, capture_output=True, text=True, timeout=timeout, env=env)
        assert done.returncode == 0, (argv, done.stdout[-3000:], done.stderr[-3000:])
        return done.stdout

    site = run(str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").strip()
    where = run(str(python), "-c", (
        "import importlib.metadata as md, importlib.resources as res, walker, gait_search\n"
        "print(walker.__file__); print(gait_search.__file__); print(md.version('euplotes-walker'))\n"
        "import numpy as np\n"
        "nets = [p for p in res.files('gait_search').rglob('*.npz')]\n"
        "assert nets and all(len(np.load(p).files) > 0 for p in nets), nets\n"
        "print(walker.default_geometry().n_cirri)\n")).splitlines()
    assert Path(where[0]).resolve().is_relative_to(Path(site).resolve()), where[0]
    assert Path(where[1]).resolve().is_relative_to(Path(site).resolve()), where[1]
    assert not Path(where[0]).resolve().is_relative_to(ROOT), "the checkout's walker was imported"
    assert where[2] == package_version() and where[3] == "14"
    for name in _data_files():
        assert (Path(site) / name).is_file(), name

    walker_cmd = str(bindir / "walker")
    out = run(walker_cmd, "mcts", "--steps", "5", "--no-animation", "--out", str(work / "mcts"))
    assert out.startswith("mcts: 5 steps, distance_x ") and (work / "mcts" / "result.json").is_file(), out
    assert "distance_x = 0.050000" in run(walker_cmd, "simulate", "--legs", "12,3,2")
    env_file = run(str(python), "-c", (
        "import gymnasium as gym, walker.env\n"
        "env = gym.make('walker/Euplotes-v0'); obs, info = env.reset(seed=0)\n"
        "print(walker.env.__file__)")).strip()
    assert Path(env_file).resolve().is_relative_to(Path(site).resolve()), env_file


def test_version_option_prints_the_package_version(cli):
    rc, out, err = cli("--version")
    assert (rc, err) == (0, "")
    assert out == f"walker {package_version()}\n"


# -- the README and the pages: for a newcomer ------------------------------------------------------------------

INTERNAL_WORDS = re.compile(r"\b(?:this|last|next|previous) round\b|\brounds?\b|\bissues?\b", re.I)
A_TIME = re.compile(r"\b\d+(?:\.\d+)?\s?(?:ms|µs|s)\b")
A_DATE_OR_RATIO = re.compile(r"\b20\d\d-\d\d-\d\d\b|\b(?:January|February|March|April|May|June|July|August|"
                             r"September|October|November|December) 20\d\d\b|\d×|× the|\bratios?\b")
PAGES = sorted((ROOT / "docs" / "pages").glob("*.md"))


def _blocks(text: str) -> list[str]:
    """Paragraphs, tables and code blocks, in order (a code block may hold blank lines)."""
    blocks, current, fenced = [], [], False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        if not line.strip() and not fenced:
            if current:
                blocks.append("\n".join(current))
            current = []
        else:
            current.append(line)
    return blocks + (["\n".join(current)] if current else [])


def test_readme_is_short_and_free_of_internal_wording():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert 150 <= len(text.splitlines()) <= 200, len(text.splitlines())
    for path in [ROOT / "README.md", *PAGES]:
        if path.name == "changelog.md":  # the changelog page includes CHANGELOG.md, a record of its own
            continue
        found = INTERNAL_WORDS.findall(path.read_text(encoding="utf-8"))
        assert not found, (path.name, found)
    assert re.search(r"MP4[^\n]*imageio-ffmpeg", text), "the render line says what MP4 needs"


@pytest.mark.parametrize("path", [ROOT / "README.md", *PAGES], ids=lambda p: p.name)
def test_every_quoted_time_names_its_machine_and_date_or_is_a_ratio(path):
    """A time stands in a paragraph or table that names when and where it was measured (or gives a
    ratio), or in the one just before or after it (the note under a table, the line under a sample),
    or under a page-wide note that does."""
    text = path.read_text(encoding="utf-8")
    if path.name == "changelog.md":
        return
    page_note = re.search(r'!!! note "Where the times come from"\n(?:    .*\n)+', text)
    if page_note and A_DATE_OR_RATIO.search(page_note.group(0)):
        return
    blocks = _blocks(text)
    for i, block in enumerate(blocks):
        if A_TIME.search(block) and not block.startswith("```"):
            near = "\n".join(blocks[max(i - 1, 0):i + 2])
            assert A_DATE_OR_RATIO.search(near), (path.name, block[:200])
