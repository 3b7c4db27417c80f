"""The documentation in the repository: README.md is a front page of at most 12 kB, and every
relative link in README.md and docs/*.md resolves (to a file or folder in the repository, and to a
heading of the target page where the link names one). Links are read with markdown-it (the parser
rich already depends on), so links inside code are not links, as on GitHub."""

from __future__ import annotations

import re
import shlex
import sys
import unicodedata
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
from markdown_it import MarkdownIt
from pydantic import ValidationError

from mimic.config_reference import iter_keys
from mimic.errors import ConfigError
from tests.conftest import REPO

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

README = REPO / "README.md"
PAGES = [README, *sorted((REPO / "docs").glob("*.md"))]
README_MAX_BYTES = 12_000
FILE_SUFFIXES = {"py", "json", "toml", "csv", "parquet", "md", "png", "html", "bag", "mcap"}


def _tokens(path: Path) -> list:
    return MarkdownIt("commonmark").enable("table").parse(path.read_text(encoding="utf-8"))


def _inline_text(token) -> str:
    """Heading text as GitHub slugs it: text and code spans, no markup."""
    return "".join(c.content for c in token.children or [] if c.type in ("text", "code_inline"))


def slug(text: str) -> str:
    """GitHub's heading anchor (github-slugger): lower case, punctuation dropped (letters, digits,
    marks, connectors, spaces and hyphens kept), each space a hyphen."""
    kept = "".join(
        ch
        for ch in text.lower()
        if ch in " -" or unicodedata.category(ch)[0] in "LNM" or unicodedata.category(ch) == "Pc"
    )
    return kept.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown page (repeats get -1, -2, ... as on GitHub)."""
    tokens = _tokens(path)
    seen: dict[str, int] = {}
    out = set()
    for i, tok in enumerate(tokens):
        if tok.type == "heading_open":
            base = slug(_inline_text(tokens[i + 1]))
            n = seen.get(base, 0)
            seen[base] = n + 1
            out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(path: Path) -> list[str]:
    """Targets of every link and image of a page (not those inside code)."""
    out = []
    for tok in _tokens(path):
        for child in tok.children or []:
            if child.type == "link_open":
                out.append(str(child.attrs.get("href", "")))
            elif child.type == "image":
                out.append(str(child.attrs.get("src", "")))
    return out


def broken_links(path: Path, root: Path = REPO) -> list[str]:
    """The relative links of ``path`` that do not resolve inside ``root``, each with the reason."""
    bad = []
    for href in links(path):
        parts = urlsplit(href)
        if parts.scheme or parts.netloc:  # http(s), mailto: not checked (no network in tests)
            continue
        target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
        if not target.exists():
            bad.append(f"{href}: no such file {target}")
            continue
        try:
            target.relative_to(root)
        except ValueError:
            bad.append(f"{href}: points outside the repository ({target})")
            continue
        if parts.fragment and target.suffix == ".md":
            if parts.fragment not in anchors(target):
                bad.append(f"{href}: no heading #{parts.fragment} in {target.name}")
    return bad


#: A path under tests/ as the docs and the tests' docstrings name it (a file, a folder, a glob).
TEST_PATH = re.compile(r"\btests/[A-Za-z0-9_/*.-]*[A-Za-z0-9_/*]")
TEST_PAGES = [*PAGES, *sorted((REPO / "tests").rglob("*.md"))]


def missing_test_paths(path: Path, root: Path = REPO) -> list[str]:
    """The ``tests/...`` paths ``path`` names that match nothing under ``root``: the test layout
    mirrors the package, so a mention of an old flat path (``tests/test_x.py``) is stale."""
    text = path.read_text(encoding="utf-8")
    named = sorted(set(TEST_PATH.findall(text)))
    return [name for name in named if not any(root.glob(name.rstrip("/")))]


def test_readme_is_a_front_page() -> None:
    size = len(README.read_bytes())
    assert size <= README_MAX_BYTES, (
        f"README.md is {size} bytes, more than {README_MAX_BYTES}: move reference material to docs/"
    )


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_resolve(page: Path) -> None:
    assert links(page), f"{page.name} links to nothing"
    bad = broken_links(page)
    assert not bad, f"{page.relative_to(REPO)}: broken links:\n" + "\n".join(bad)


def test_readme_does_not_point_outside_the_repository() -> None:
    text = README.read_text(encoding="utf-8")
    assert not re.search(r"\.\./shared|\.\./[A-Za-z]", text), "README.md names a path outside"


def test_readme_keeps_the_makefile_commands() -> None:
    """The two commands of the front page are the Makefile's targets, spelled as it has them."""
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    text = README.read_text(encoding="utf-8")
    for target in ("demo", "test"):
        assert re.search(rf"^{target}:", makefile, re.M), f"Makefile has no {target} target"
        assert f"make {target}" in text


def command_lines(path: Path) -> list[str]:
    """Every ``mimic ...`` command of a page: lines of code blocks (``$ `` prompts dropped,
    ``\\`` continuations joined, ``&&`` / ``|`` / ``;`` chains split) and inline code spans."""
    found = []
    for tok in _tokens(path):
        if tok.type in ("fence", "code_block"):
            text = re.sub(r"\s*\\\n\s*", " ", tok.content)
            found += [line.strip().removeprefix("$ ") for line in text.splitlines()]
        for child in tok.children or []:
            if child.type == "code_inline":
                found.append(child.content)
    out = []
    for line in found:
        out += [p.strip() for p in re.split(r"&&|\||;", line) if p.strip().startswith("mimic ")]
    return out


def unknown_options(path: Path, commands: dict[str, set[str]]) -> list[str]:
    """``mimic`` commands of ``path`` naming a command or a ``--option`` the CLI does not have."""
    bad = []
    for line in command_lines(path):
        try:
            words = shlex.split(line, comments=True)
        except ValueError:  # an unbalanced quote in prose-like code: not a command line
            continue
        if len(words) < 2 or words[1].startswith("-"):
            continue
        name = words[1]
        if name not in commands:
            bad.append(f"{line}: no command {name!r}")
            continue
        for word in words[2:]:
            opt = word.strip("[],").split("=")[0]
            if opt.startswith("--") and opt not in commands[name]:
                bad.append(f"{line}: `mimic {name}` has no option {opt}")
    return bad


@pytest.fixture(scope="module")
def cli_commands() -> dict[str, set[str]]:
    """Command name -> its options (both spellings of a flag), from the Typer app itself."""
    import typer.main

    from mimic.cli import app

    group = typer.main.get_command(app)
    return {
        name: {o for p in cmd.params for o in (*p.opts, *getattr(p, "secondary_opts", ()))}
        for name, cmd in group.commands.items()  # type: ignore[attr-defined]
    }


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_documented_commands_exist(page: Path, cli_commands: dict[str, set[str]]) -> None:
    """Every ``mimic CMD --option`` in the docs is a command and an option the CLI has."""
    bad = unknown_options(page, cli_commands)
    assert not bad, f"{page.relative_to(REPO)}: commands that do not match the CLI:\n" + "\n".join(
        bad
    )


def toml_blocks(path: Path) -> list[str]:
    """The ``toml`` code blocks of a page."""
    return [t.content for t in _tokens(path) if t.type == "fence" and t.info.strip() == "toml"]


def config_key_spans(path: Path) -> list[tuple[str, str]]:
    """(span, key) for every inline code span that names a config key: ``section.key`` (first
    part a section of some config model), ``[section] key`` or ``[section]``."""
    from mimic.config_reference import config_models

    sections = {
        k.key.split(".")[0]
        for model in config_models().values()
        for k in iter_keys(model)
        if "." in k.key
    }
    out = []
    for tok in _tokens(path):
        for child in tok.children or []:
            if child.type != "code_inline":
                continue
            span = child.content.strip()
            if m := re.fullmatch(r"\[([a-z_]+)\](?:\s+([a-z_0-9]+)(?:\s*=.*)?)?", span):
                out.append((span, m.group(1) + ("." + m.group(2) if m.group(2) else "")))
            elif (
                re.fullmatch(r"[a-z_]+(\.[a-z_0-9]+)+", span)
                and span.split(".")[0] in sections
                and span.rsplit(".", 1)[1] not in FILE_SUFFIXES  # events.py is a module
            ):
                out.append((span, span))
    return out


@pytest.mark.parametrize(
    "page", [p for p in PAGES if p.name != "config.md"], ids=lambda p: str(p.relative_to(REPO))
)
def test_documented_config_keys_exist(page: Path) -> None:
    """Config keys named in the docs are keys of a config model, and a ``toml`` block of the
    docs is a valid config file of some stage: a renamed key cannot stay in the docs (config.md
    is generated from the models, see test_config_reference.py)."""
    from mimic.config_reference import config_models

    keys = {k.key for model in config_models().values() for k in iter_keys(model)}
    prefixes = {key.rsplit(".", 1)[0] for key in keys if "." in key}
    bad = [
        f"`{span}`: no config key {key}"
        for span, key in config_key_spans(page)
        if key not in keys and key not in prefixes
    ]
    for block in toml_blocks(page):
        data = tomllib.loads(block)
        if not any(_validates(model, data) for model in config_models().values()):
            bad.append(f"a toml block is no valid config of any stage:\n{block}")
    assert not bad, f"{page.relative_to(REPO)}:\n" + "\n".join(bad)


def _validates(model, data: dict) -> bool:
    try:
        model.model_validate(data)
    except (ValidationError, ConfigError):  # TrainConfig names its bad keys in a ConfigError
        return False
    return True


def test_the_link_checker_finds_broken_links(tmp_path: Path) -> None:
    """The checker itself: a missing file, a missing heading and a path outside are reported;
    a good link, a heading anchor with code and punctuation, and links in code are not."""
    repo = tmp_path / "repo"
    (repo / "docs").mkdir(parents=True)
    (tmp_path / "outside.md").write_text("# Outside\n")
    (repo / "docs" / "other.md").write_text("# T\n\n## Simulating the throw: `mimic sim-throw`\n")
    page = repo / "README.md"
    page.write_text(
        "[ok](docs/other.md) [ok](docs/other.md#simulating-the-throw-mimic-sim-throw) [ok](docs/)\n"
        "[web](https://example.org/x.md) [gone](missing.md) [no heading](docs/other.md#nothing)\n"
        "[out](../outside.md) `[in code](missing2.md)`\n\n```\n[in a block](missing3.md)\n```\n"
    )
    bad = broken_links(page, root=repo)
    assert len(bad) == 3, bad
    assert "missing.md" in bad[0] and "#nothing" in bad[1] and "outside" in bad[2], bad


def test_the_command_checker_finds_unknown_options(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text(
        "Run `mimic plan x.csv --out t.json [--method throw]` or `mimic plan --nope`.\n\n"
        "```console\n$ mimic plan p.csv \\\n    --out t.json --bad && mimic sim-throw t.json\n"
        "mimic fly away  # no such command\n```\n"
    )
    commands = {"plan": {"--out", "--method"}, "sim-throw": {"--out"}}
    assert unknown_options(page, commands) == [
        "mimic plan --nope: `mimic plan` has no option --nope",
        "mimic plan p.csv --out t.json --bad: `mimic plan` has no option --bad",
        "mimic fly away  # no such command: no command 'fly'",
    ]


@pytest.mark.parametrize("page", TEST_PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_named_test_paths_exist(page: Path) -> None:
    missing = missing_test_paths(page)
    assert not missing, f"{page.relative_to(REPO)} names test paths that do not exist: {missing}"


def test_test_modules_name_existing_test_paths() -> None:
    """The tests' own docstrings and messages (this file's checker examples aside)."""
    modules = [p for p in sorted((REPO / "tests").rglob("*.py")) if p != Path(__file__).resolve()]
    missing = {str(p.relative_to(REPO)): m for p in modules if (m := missing_test_paths(p))}
    assert not missing, f"test modules name test paths that do not exist: {missing}"


def test_the_test_path_checker_finds_stale_paths(tmp_path: Path) -> None:
    """The checker itself: a moved test file and a missing folder are reported; an existing file,
    folder, glob and ``file::test`` name are not."""
    (tmp_path / "tests" / "robot").mkdir(parents=True)
    (tmp_path / "tests" / "robot" / "test_arm.py").write_text("")
    page = tmp_path / "page.md"
    page.write_text(
        "See `tests/robot/test_arm.py`, tests/robot/, `tests/robot/test_*.py` and\n"
        "tests/robot/test_arm.py::test_fk. Stale: `tests/test_arm.py`, tests/sim/.\n"
    )
    assert missing_test_paths(page, root=tmp_path) == ["tests/sim/", "tests/test_arm.py"]
