"""The commands the docs show a user still run: whole commands in code blocks parse with the
real CLI, the options named in inline fragments exist, and the repository files they point at
are there (a checkpoint dropped from the tree once left a README example that failed). Every
repository path the docs name, in prose as well, exists, and the tables of the shipped policies
carry the figures `vsearch campaign ship` measured."""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from vsearch_core.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md")), "campaign/README.md",
        "vsearch_core/agents/shipped/README.md", "vsearch_core/experiments/results/README.md"]
# Tokens under these folders name files that ship with the repository (outputs go elsewhere).
REPO_PATH = re.compile(r"^(campaign|studies|vsearch_core|scripts|benchmarks)/")
OUTPUT_OPTIONS = {"--out"}


def fenced_commands(text: str) -> list[str]:
    """Whole `vsearch ...` lines in fenced code blocks, their trailing comments removed."""
    lines = []
    for block in re.findall(r"^```[a-z]*\n(.*?)^```", text, re.S | re.M):
        lines += [line.split(" #")[0].strip() for line in block.splitlines() if line.strip().startswith("vsearch ")]
    return lines


def inline_fragments(text: str) -> list[str]:
    """`vsearch ...` spans in prose: often fragments with placeholders, so only their options are checked."""
    return re.findall(r"`(vsearch [^`\n]+)`", text)


def subparser_for(parser: argparse.ArgumentParser, words: list[str]) -> tuple[argparse.ArgumentParser, list[str]]:
    """Walk `words` down the sub-commands; return the deepest parser reached and the words left."""
    while words:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or words[0] not in subs[0].choices:
            break
        parser, words = subs[0].choices[words[0]], words[1:]
    return parser, words


def options_of(parser: argparse.ArgumentParser) -> set[str]:
    """The parser's options, and its sub-commands' where a placeholder (`...`) stands for the sub-command."""
    known = set()
    for action in parser._actions:
        known |= set(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                known |= options_of(child)
    return known


def commands() -> list[tuple[str, str, bool]]:
    found = []
    for doc in DOCS:
        text = (ROOT / doc).read_text()
        found += [(doc, c, True) for c in fenced_commands(text)]
        found += [(doc, c, False) for c in inline_fragments(text)]
    return found


def test_the_docs_show_commands():
    whole = [c for c in commands() if c[2]]
    assert len(whole) >= 20, whole  # the README's tour alone has more; a broken extractor finds none


@pytest.mark.parametrize("doc,command,whole", commands(), ids=lambda v: v if isinstance(v, str) else None)
def test_a_documented_command_is_current(doc, command, whole):
    words = shlex.split(command)[1:]
    parser = build_parser()
    if whole:
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                parser.parse_args(words)
            except SystemExit as exit_:
                assert not exit_.code, f"{doc}: `{command}` no longer parses: {err.getvalue().strip()}"
    sub, rest = subparser_for(parser, words)
    known = options_of(sub)
    for i, word in enumerate(rest):
        if word.startswith("--"):
            assert word.split("=")[0] in known, f"{doc}: `{command}` uses {word}, which `{sub.prog}` lacks"
        elif REPO_PATH.match(word) and not any(ch in word for ch in "*?[") and rest[i - 1] not in OUTPUT_OPTIONS:
            assert (ROOT / word).exists(), f"{doc}: `{command}` names {word}, which is not in the repository"


# A path in a doc's prose or code that names something in the repository: under one of its
# top-level folders, or relative (`../X`) to the doc itself.
TOP_FOLDERS = ("vsearch_core", "server", "studies", "webui", "tests", "benchmarks", "campaign", "docs", "scripts",
               "requirements", r"\.ci")
TOP = "|".join(TOP_FOLDERS)
NAMED_PATH = re.compile(r"(?<![\w./$<>-])((?:\.\./)+[\w./{},*-]+|(?:" + TOP + r")/[\w./{},*-]*)")


def expand(path: str) -> list[str]:
    """`a/{x,y}.md` -> both names; `{slug}` and capitals-only segments (`RUN`, `NAME`) are placeholders: globs."""
    match = re.search(r"\{([^{}]*)\}", path)
    if match and "," in match.group(1):
        return [p for alt in match.group(1).split(",") for p in expand(path[:match.start()] + alt + path[match.end():])]
    path = re.sub(r"\{[^{}]*\}", "*", path)
    return ["/".join("*" if re.fullmatch(r"[A-Z][A-Z_]*", seg) else seg for seg in path.split("/"))]


def named_paths() -> list[tuple[str, str]]:
    found = []
    for doc in DOCS:
        for token in NAMED_PATH.findall((ROOT / doc).read_text()):
            found.append((doc, token.rstrip(".,:;)")))
    return found


def test_the_docs_name_repository_paths():
    paths = named_paths()
    assert len({p for _, p in paths}) >= 40, paths  # a broken extractor finds none


@pytest.mark.parametrize("doc,path", sorted(set(named_paths())))
def test_a_path_the_docs_name_exists(doc, path):
    base = (ROOT / doc).parent if path.startswith("../") else ROOT
    for name in expand(path):
        target = (base / name).resolve()
        assert target.is_relative_to(ROOT), f"{doc} names {path}, outside the repository"
        if "*" in name:
            assert list(base.glob(name)), f"{doc} names {path}, and nothing in the repository matches it"
        else:
            assert target.exists(), f"{doc} names {path}, which is not in the repository"


@pytest.mark.parametrize("doc", ["README.md", "docs/PERFORMANCE.md"])
def test_the_tables_of_shipped_policies_match_their_metrics(doc):
    """The docs' figures for the shipped policies are the ones `vsearch campaign ship` measured."""
    import json

    metrics = json.loads((ROOT / "vsearch_core/agents/shipped/metrics.json").read_text())
    metrics.pop("generated_by")  # the command that writes the file, beside one entry per policy
    text = (ROOT / doc).read_text()
    header = "| policy | source | env steps | wall hours | SPL | success | length |"
    rows = text[text.index(header):].split("\n\n")[0].splitlines()[2:]
    assert len(rows) == len(metrics) == 6
    for row in rows:
        name, _, steps, hours, _, _, length = [c.strip() for c in row.strip("|").split("|")][:7]
        m = metrics[name.replace(" ", "_")]
        assert int(steps.replace(",", "")) == m["env_steps"], name
        assert hours == f"{m['wall_seconds'] / 3600:.1f}", name
        assert length.split(" ± ")[0] == f"{m['test']['length']['mean']:.1f}", name


def test_no_two_test_files_share_a_name():
    """pytest imports test files by basename (no packages under tests/): two files of one name stop the whole run."""
    names = [p.name for p in ROOT.glob("tests/**/test_*.py")]
    assert sorted(n for n in set(names) if names.count(n) > 1) == []
