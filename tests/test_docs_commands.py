"""The commands the docs show a user still run: whole commands in code blocks parse with the
real CLI, the options named in inline fragments exist, and the repository files they point at
are there (a checkpoint dropped from the tree once left a README example that failed)."""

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
DOCS = ["README.md", "docs/STUDIES.md", "docs/DEPLOY.md", "docs/API.md", "campaign/README.md",
        "vsearch_core/agents/shipped/README.md"]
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


def test_the_readme_table_of_shipped_policies_matches_their_metrics():
    """The README's figures for the shipped policies are the ones `vsearch campaign ship` measured."""
    import json

    metrics = json.loads((ROOT / "vsearch_core/agents/shipped/metrics.json").read_text())
    text = (ROOT / "README.md").read_text()
    header = "| policy | source | env steps | wall hours | SPL | success | length |"
    rows = text[text.index(header):].split("\n\n")[0].splitlines()[2:]
    assert len(rows) == len(metrics) == 6
    for row in rows:
        name, _, steps, hours, _, _, length = [c.strip() for c in row.strip("|").split("|")][:7]
        m = metrics[name.replace(" ", "_")]
        assert int(steps.replace(",", "")) == m["env_steps"], name
        assert hours == f"{m['wall_seconds'] / 3600:.1f}", name
        assert length.split(" ± ")[0] == f"{m['test']['length']['mean']:.1f}", name
