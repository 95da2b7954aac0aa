"""``unitsel studio``: serve the studio page (:mod:`unitsel.studio`) on this machine.

Without ``-c CORPUS`` it serves the built-in demo speaker: the demo corpus of ``unitsel say``,
found (and built on first use) through the ``unitsel.demo_corpus`` entry point that
``corpus_tools`` registers, since unitsel never imports corpus_tools. It binds to 127.0.0.1
unless ``--host`` says otherwise, and says where it listens.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from importlib.util import find_spec
from pathlib import Path

from unitsel.errors import UnitselError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
#: The modules of the optional extra ``studio`` (pyproject.toml).
WEB_STACK = {"starlette": "starlette", "uvicorn": "uvicorn", "python_multipart": "python-multipart"}


def add_studio_command(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``unitsel studio`` to the ``unitsel`` subcommands; returns its parser."""
    p = subparsers.add_parser(
        "studio",
        help="a local web page: type a sentence, watch the speaker say it, see the chosen clips",
        description="Serve the studio page: type a sentence (or upload an alignment and its "
        "audio), watch the corpus speaker say it, see which clips were chosen and why (VD, TG, "
        "SD, joins, backoffs) and download the mp4 and every cue format. Needs the extra "
        "'studio' (pip install 'unitsel[studio]').",
    )
    p.add_argument("-c", "--corpus", metavar="CORPUS",
                   help="corpus directory (default: the built-in demo speaker of unitsel say)")
    p.add_argument("--lang", choices=("zh", "en"), default="zh",
                   help="language of the demo speaker when no -c is given (default zh)")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to listen on (default {DEFAULT_HOST}: this machine only; "
                   "0.0.0.0 serves every network the machine is on)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"port to listen on (default {DEFAULT_PORT}; 0: any free port)")
    p.set_defaults(run=run_studio)
    return p


def check_web_stack() -> None:
    """Raise ``UnitselError`` naming the extra when the studio's web stack is not installed."""
    missing = [package for module, package in WEB_STACK.items() if find_spec(module) is None]
    if missing:
        raise UnitselError(f"unitsel studio needs its web stack ({', '.join(missing)} not "
                           "installed): pip install 'unitsel[studio]' (or '.[studio]' in a "
                           "clone)")


def demo_corpus(language: str) -> Path:
    """The demo speaker's corpus (built into the user cache on first use)."""
    from importlib.metadata import entry_points

    for entry in entry_points(group="unitsel.demo_corpus"):
        if entry.name == "ensure":
            return Path(entry.load()(language))
    raise UnitselError("the demo speaker is not installed (corpus_tools is missing); give a "
                       "corpus with -c CORPUS")


def run_studio(args: argparse.Namespace) -> int:
    """Run ``unitsel studio`` until Ctrl-C."""
    if not 0 <= args.port <= 65535:
        raise UnitselError(f"--port must be in 0..65535, got {args.port}")
    check_web_stack()
    from unitsel.studio.jobs import Studio
    from unitsel.studio.server import StudioServer

    corpus = Path(args.corpus) if args.corpus else demo_corpus(args.lang)
    studio = Studio(corpus)
    try:
        server = StudioServer(studio, args.host, args.port)
        # a SIGTERM before uvicorn takes over its signals (or re-raised by it) still cleans up
        signal.signal(signal.SIGTERM, _exit_on_sigterm)
        _serve(server, corpus)
    finally:
        studio.close()
    print(f"unitsel studio: stopped; removed {studio.workdir}", file=sys.stderr)
    return 0


def _exit_on_sigterm(signum: int, frame) -> None:
    raise SystemExit(128 + signum)


def _serve(server, corpus: Path) -> None:
    studio = server.studio
    reach = ("this machine only; --host 0.0.0.0 to serve the network"
             if server.host in ("127.0.0.1", "localhost", "::1")
             else "reachable from other machines on the network")
    print(f"unitsel studio: serving {corpus} ({studio.corpus.language}, "
          f"{len(studio.corpus.recordings)} recordings) at {server.url} ({reach}); "
          f"generated files in {studio.workdir}, removed on exit; Ctrl-C to stop",
          file=sys.stderr, flush=True)
    with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C is how a server stops: no failure
        server.run()


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "add_studio_command", "check_web_stack",
           "demo_corpus", "run_studio"]
