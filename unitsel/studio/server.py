"""The studio's web server: the page (``static/``) and the JSON API it uses (README: unitsel
studio), on Starlette served by uvicorn.

Routes
    ``GET /`` the page; ``GET /static/...`` its script and style; ``GET /api/corpus`` the corpus
    summary; ``POST /api/synthesize`` a synthesis (JSON, or a multipart form with an
    ``alignment`` file and its ``audio``); ``GET /api/status`` the render in progress (frames
    done, requests waiting); ``GET /api/clips/ID.png`` the frames of corpus clip ``ID``;
    ``GET /files/...`` the mp4 and cue files of the answers (from the temporary folder).

A mistake in the request answers 400 with ``{"error": MESSAGE}``, MESSAGE being what the
command line prints after ``error:`` for the same mistake (:func:`unitsel.errors.error_text`);
a bug of unitsel answers 500 and prints its traceback on the server's stderr. Renders run one
at a time on a worker thread (:class:`unitsel.studio.jobs.Studio`); the temporary folder is
removed when the server stops.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import threading
import traceback
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from unitsel.errors import MEMORY_MESSAGE, UnitselError, error_text
from unitsel.files import describe_os_error
from unitsel.studio.jobs import MAX_UPLOAD_BYTES, Studio, Upload, read_request

STATIC = Path(__file__).resolve().parent / "static"
BUG_MESSAGE = ("this is a bug in unitsel, not a mistake of yours; please report it to the "
               "unitsel issue tracker with the request and the traceback the server printed")


def user_error(error: BaseException) -> str | None:
    """The message a user is shown for ``error`` (as the commands' error boundary words it),
    or None when it is a bug of unitsel."""
    if isinstance(error, UnitselError):
        return error_text(str(error))
    if isinstance(error, OSError):
        return error_text(describe_os_error(error))
    if isinstance(error, MemoryError):
        return MEMORY_MESSAGE
    return None


def _error_response(error: BaseException) -> JSONResponse:
    message = user_error(error)
    if message is not None:
        return JSONResponse({"error": message}, status_code=400)
    traceback.print_exception(error, file=sys.stderr)
    return JSONResponse({"error": BUG_MESSAGE}, status_code=500)


def create_app(studio: Studio) -> Starlette:
    """The Starlette application serving ``studio`` (module docstring)."""

    def url_of(path: Path) -> str:
        return "/files/" + path.relative_to(studio.workdir).as_posix()

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "index.html", media_type="text/html; charset=utf-8")

    async def corpus(request: Request) -> Response:
        return JSONResponse(studio.corpus_summary())

    async def status(request: Request) -> Response:
        return JSONResponse(studio.state.to_dict())

    async def clip(request: Request) -> Response:
        try:
            png = studio.clip_strip(int(request.path_params["unit_id"]))
        except UnitselError as error:
            return JSONResponse({"error": error_text(str(error))}, status_code=404)
        return Response(png, media_type="image/png")

    async def synthesize(request: Request) -> Response:
        try:
            synthesis_request = await _read(request, studio.corpus.language)
            answer = await run_in_threadpool(studio.synthesize, synthesis_request, url_of)
        except Exception as error:  # the boundary: a message for the user, or a bug
            return _error_response(error)
        return JSONResponse(answer)

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette):
        yield
        # here, not after the server returns: uvicorn re-raises a SIGTERM once it has stopped
        await run_in_threadpool(studio.close)

    routes = [
        Route("/", index),
        Route("/api/corpus", corpus),
        Route("/api/status", status),
        Route("/api/synthesize", synthesize, methods=["POST"]),
        Route("/api/clips/{unit_id:int}.png", clip),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
        Mount("/files", StaticFiles(directory=studio.workdir), name="files"),
    ]
    return Starlette(routes=routes, lifespan=lifespan)


async def _read(request: Request, language: str):
    """The :class:`~unitsel.studio.jobs.StudioRequest` of a JSON body or a multipart form."""
    kind = request.headers.get("content-type", "")
    if kind.startswith("multipart/form-data"):
        from starlette.exceptions import HTTPException

        try:
            form = await request.form(max_files=3, max_fields=20,
                                      max_part_size=MAX_UPLOAD_BYTES)
        except HTTPException as error:  # too many files or fields, a field too long
            raise UnitselError(f"the upload was refused: {error.detail} (send at most an "
                               "alignment, its audio and the recording)") from None
        fields: dict[str, Any] = {}
        files: dict[str, Upload] = {}
        for key, value in form.multi_items():
            if hasattr(value, "read"):
                if value.size is not None and value.size > MAX_UPLOAD_BYTES:
                    raise UnitselError(f"{value.filename}: {value.size // 2**20} MB; uploads "
                                       f"are files of at most {MAX_UPLOAD_BYTES // 2**20} MB")
                if value.filename:
                    files[key] = Upload(value.filename, await value.read())
            else:
                fields[key] = value
        return read_request(fields, language, alignment=files.get("alignment"),
                            audio=files.get("audio"), video=files.get("video"))
    try:
        fields = await request.json()
    except ValueError:
        raise UnitselError('the request body is not JSON; send {"text": "...", "lang": '
                           '"zh"} (or a multipart form with an alignment file)') from None
    return read_request(fields, language)


class StudioServer:
    """The studio served by uvicorn on ``host:port`` (``port=0``: a free port), in the
    foreground (:meth:`run`) or on a thread (:meth:`start`, :meth:`stop`; the tests)."""

    def __init__(self, studio: Studio, host: str = "127.0.0.1", port: int = 8765):
        import uvicorn

        self.studio = studio
        self.host = host
        try:
            self.socket = socket.create_server((host, port))
        except OSError as error:
            raise UnitselError(f"cannot listen on {host}:{port} ({describe_os_error(error)}); "
                               "choose another --port or --host") from None
        self.port = self.socket.getsockname()[1]
        config = uvicorn.Config(create_app(studio), log_level="warning", lifespan="on")
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def run(self) -> None:
        """Serve until interrupted (Ctrl-C, which uvicorn re-raises as ``KeyboardInterrupt``
        once it has stopped, or SIGTERM); the studio is closed on the way out."""
        try:
            self.server.run(sockets=[self.socket])
        finally:
            self.socket.close()
            self.studio.close()

    def start(self) -> StudioServer:
        """Serve on a thread; returns when the server answers."""
        self._thread = threading.Thread(target=self.run, name="unitsel-studio", daemon=True)
        self._thread.start()
        while not self.server.started:
            if not self._thread.is_alive():
                raise RuntimeError("the studio server stopped while starting")
            self._thread.join(0.05)
        return self

    def stop(self) -> None:
        """Stop the thread started by :meth:`start` (the temporary folder is removed)."""
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(30)


__all__ = ["BUG_MESSAGE", "STATIC", "StudioServer", "create_app", "user_error"]
