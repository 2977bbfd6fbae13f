"""`make docs` hooks. Links from a guide to a file of the repository outside docs/ (``../reports/perception.md``)
have no page in the built site, so they are shown as the repository path they name, in code, instead of a link
that would lead nowhere (links between the guides and to the API pages stay links; tests/test_docs.py checks that
every relative link of the guides names a file that exists). The docstrings' Sphinx roles are dropped on the API pages."""

from __future__ import annotations

import re
from typing import Any

#: ``[text](../path#anchor)``: a relative link that leaves docs/.
OUTSIDE_DOCS = re.compile(r"\[([^\]]+)\]\(\.\./([^)#\s]+)(#[^)\s]*)?\)")


def on_page_markdown(markdown: str, **kwargs: Any) -> str:
    """The page's markdown with each link out of docs/ written as ``text (`path`)``."""
    return OUTSIDE_DOCS.sub(lambda m: f"{m.group(1)} (`{m.group(2)}{m.group(3) or ''}`)", markdown)


#: A Sphinx role before inline code, as the docstrings write cross-references (``:func:`mean_speed```): the API pages
#: show the code alone.
SPHINX_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|exc|obj|const):(?=\s*<code>)")


def on_page_content(html: str, **kwargs: Any) -> str:
    """The page's HTML without the Sphinx role names in front of the docstrings' inline code."""
    return SPHINX_ROLE.sub("", html)
