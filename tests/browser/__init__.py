"""Browser tests: the annotator in real headless Chromium against the real server."""
