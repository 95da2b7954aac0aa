"""``unitsel studio``: a local web page to type a sentence, watch the corpus speaker say it, see
why each clip was chosen and take the cues away (README: unitsel studio).

:mod:`unitsel.studio.jobs` reads requests and renders them one at a time
(:class:`~unitsel.studio.jobs.Studio`); :mod:`unitsel.studio.server` serves the page in
``static/`` (plain HTML, JavaScript and CSS, nothing loaded from the internet) and the JSON API it
uses. The web stack (Starlette, uvicorn, python-multipart) is the optional extra ``studio``.
"""
