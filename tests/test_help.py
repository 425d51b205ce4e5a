"""Every command's ``--help`` says what it does, with examples and where the docs are."""

from __future__ import annotations

import runpy
import sys

import pytest

from bench.cli import COMMANDS

# runpy's note that a module is imported before it runs as __main__ (what `kkl-bench` does too)
pytestmark = pytest.mark.filterwarnings("ignore:.*found in sys.modules:RuntimeWarning")


@pytest.mark.parametrize("name", [n for n in COMMANDS if n != "run"])  # run: Hydra's page (test_config)
def test_every_command_has_a_description_examples_and_docs(name: str, monkeypatch, capsys) -> None:
    module = COMMANDS[name][0]
    monkeypatch.setattr(sys, "argv", [module, "--help"])
    with pytest.raises(SystemExit) as exc:
        runpy.run_module(module, run_name="__main__")
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "examples:" in out and "docs:" in out, out
    description = out.split("\n\n")[1]
    assert description.rstrip().endswith("."), description  # a whole sentence, not cut off


def test_the_console_script_lists_every_subcommand(capsys) -> None:
    from bench.cli import main

    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in COMMANDS)
    assert main(["plto"]) == 2
    assert "did you mean plot" in capsys.readouterr().err
