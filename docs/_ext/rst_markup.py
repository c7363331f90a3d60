"""A griffe extension for the API reference: the docstrings' reStructuredText markup as Markdown.

The docstrings are written for reading in source and in ``help()``: Google-style sections with
reStructuredText inline markup. For the site, two constructs are rewritten (the source is not
changed): a cross-reference role (``:func:`name```, ``:class:`~pkg.Name``` ...) becomes the
code span ```name```, and a paragraph ending in ``::`` (an RST literal block follows) ends in
``:``. Double-backtick literals are already Markdown code spans.
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const|term|ref):`~?([^`]+)`")
_LITERAL = re.compile(r"(?<=\S)::$", re.M)


class RstMarkup(griffe.Extension):
    """Rewrite RST roles and literal-block markers in every docstring griffe loads."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            text = _ROLE.sub(lambda m: f"`{m.group(1)}`", obj.docstring.value)
            obj.docstring.value = _LITERAL.sub(":", text)
