"""The browser pages (plain HTML/JS/CSS, no build step) that the server serves.

`pages/` holds one HTML file per page; `static/` holds the scripts and the stylesheet,
served under `/static/` (server/api/routers/pages.py). The viser viewer lives in `webui.viewer`.
"""
