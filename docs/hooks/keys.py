"""MkDocs hook: the config key reference (``keys.md``) generated from the code when the site is built."""

from longjump_ocp.key_table import keys_markdown

PAGE = "keys.md"


def on_page_markdown(markdown, page, config, files):
    """The page ``keys.md`` is the generated reference; every other page is left as written."""
    return keys_markdown() if page.file.src_uri == PAGE else markdown
