"""Every ``unitsel`` and ``corpus-tools`` command in README.md parses with today's options (a
renamed or removed option fails here); that the commands run was checked by hand (see the
commit that last changed "Using it"), and ``unitsel say``/``synth`` are run by tests/cli."""

import re
import shlex
from pathlib import Path

import pytest

from corpus_tools.cli.commands import parse_args as corpus_tools_args
from unitsel.cli.main import build_parser

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_commands() -> list[str]:
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    commands = []
    for block in blocks:
        for line in block.splitlines():
            for part in re.split(r"&&", line):
                part = re.sub(r"\s+#.*$", "", part.strip())
                part = re.sub(r"^\.venv/bin/", "", part)
                if part.startswith(("unitsel ", "corpus-tools ")):
                    commands.append(part)
    return commands


def test_the_readme_has_its_commands():
    commands = readme_commands()
    assert len(commands) >= 15
    assert any(c.startswith("unitsel say") for c in commands)
    assert "source .venv/bin/activate" in README.read_text(encoding="utf-8")


@pytest.mark.parametrize("command", readme_commands())
def test_readme_command_parses(command):
    program, *argv = shlex.split(command)
    parse = build_parser().parse_args if program == "unitsel" else corpus_tools_args
    args = parse(argv)
    assert callable(getattr(args, "run", None))
