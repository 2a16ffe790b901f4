"""The predicates a SPARQL query can match: what a store must have written before it answers the query.

:func:`predicates_read` reads a query's triple patterns (a small parser over the query guard's tokens)
and returns the IRIs that stand in their predicate positions, paths included. It answers ``None``,
"any predicate", wherever it cannot be sure: a variable or a negated property set as predicate,
``DESCRIBE``, a ``BASE`` or a prefix it does not know, an update, or any syntax it does not follow.
So the answer is never too small: a triple whose predicate is not in it cannot change the result.

>>> sorted(p.rsplit("#", 1)[1] for p in predicates_read("ASK { ?o a sdt:Fridge ; sdt:isOpen true }"))
['isOpen', 'type']
>>> predicates_read("SELECT * WHERE { ?s ?p ?o }") is None
True
"""
from __future__ import annotations

import functools
from typing import Mapping

from .namespaces import PREFIXES
from .store import tokens

RDF_TYPE = "http://www.w3.org/1999/02/22-rdf-syntax-ns#type"
_GROUP_KEYWORDS = {"OPTIONAL", "MINUS", "GRAPH", "SERVICE", "UNION"}
_MODIFIERS = {"GROUP", "ORDER", "HAVING", "LIMIT", "OFFSET", "BY", "ASC", "DESC", "VALUES"}


class _Unsure(Exception):
    """The query holds something the parser does not follow: it may read any predicate."""


class _Reader:
    def __init__(self, text: str, prefixes: Mapping[str, str]) -> None:
        self.toks = [(k, t) for k, t in tokens(text) if k not in ("space", "comment")]
        self.i = 0
        self.prefixes = dict(prefixes)
        self.read: set[str] = set()

    # -- tokens -----------------------------------------------------------------------
    def peek(self, ahead: int = 0) -> tuple[str, str]:
        j = self.i + ahead
        return self.toks[j] if j < len(self.toks) else ("end", "")

    def take(self) -> tuple[str, str]:
        tok = self.peek()
        if tok[0] == "end":
            raise _Unsure("the query ends early")
        self.i += 1
        return tok

    def expect(self, text: str) -> None:
        if self.take()[1] != text:
            raise _Unsure(f"expected {text!r}")

    def keyword(self, ahead: int = 0) -> str:
        kind, tok = self.peek(ahead)
        return tok.upper() if kind == "word" and ":" not in tok else ""

    def iri(self, kind: str, tok: str) -> str:
        if kind == "iri":
            if ":" not in tok:  # relative: it would resolve against a BASE
                raise _Unsure("a relative IRI")
            return tok[1:-1]
        prefix, _, local = tok.partition(":")
        if prefix not in self.prefixes:
            raise _Unsure(f"unknown prefix {prefix!r}")
        return self.prefixes[prefix] + local

    # -- the query ----------------------------------------------------------------------
    def query(self) -> set[str]:
        while self.keyword() in ("PREFIX", "BASE"):
            if self.take()[1].upper() == "BASE":
                raise _Unsure("BASE")
            kind, name = self.take()
            _, iri = self.take()
            if kind != "word" or not name.endswith(":") or not iri.startswith("<"):
                raise _Unsure("a malformed PREFIX")
            self.prefixes[name[:-1]] = iri[1:-1]
        form = self.keyword()
        if form == "ASK":
            self.take()
            self.dataset()
            if self.keyword() == "WHERE":
                self.take()
            self.group()
        elif form == "SELECT":
            self.take()
            self.projection()
            self.dataset()
            if self.keyword() == "WHERE":
                self.take()
            self.group()
            self.modifiers()
        elif form == "CONSTRUCT":
            self.take()
            if self.keyword() == "WHERE":  # CONSTRUCT WHERE { pattern }: the template is the pattern
                self.take()
                self.group()
            else:
                self.skip_braces()  # the template writes, it does not read
                self.dataset()
                if self.keyword() == "WHERE":
                    self.take()
                self.group()
            self.modifiers()
        else:  # DESCRIBE reads every triple of its resources; an update writes
            raise _Unsure(f"query form {form or self.peek()[1]!r}")
        if self.peek()[0] != "end":
            raise _Unsure("text after the query")
        return self.read

    def dataset(self) -> None:
        while self.keyword() == "FROM":
            self.take()
            if self.keyword() == "NAMED":
                self.take()
            self.take()

    def projection(self) -> None:
        while self.keyword() in ("DISTINCT", "REDUCED"):
            self.take()
        while True:
            kind, tok = self.peek()
            if kind == "var" or tok == "*":
                self.take()
            elif tok == "(":
                self.expression_in_parens()
            else:
                return

    def modifiers(self) -> None:
        """GROUP BY, HAVING, ORDER BY, LIMIT, OFFSET and a trailing VALUES: they read no pattern."""
        while True:
            kind, tok = self.peek()
            if self.keyword() == "VALUES":
                self.take()
                self.values_block()
            elif tok == "(":
                self.expression_in_parens()
            elif self.keyword() in _MODIFIERS or kind == "var" or (kind == "other" and tok.isdigit()):
                self.take()
            else:
                return

    # -- groups and patterns ----------------------------------------------------------------
    def group(self) -> None:
        self.expect("{")
        if self.keyword() == "SELECT":  # a subquery
            self.take()
            self.projection()
            if self.keyword() == "WHERE":
                self.take()
            self.group()
            self.modifiers()
            self.expect("}")
            return
        while True:
            kind, tok = self.peek()
            kw = self.keyword()
            if tok == "}":
                self.take()
                return
            if tok == "{":
                self.group()
            elif tok == ".":
                self.take()
            elif kw in _GROUP_KEYWORDS:
                self.take()
                if kw in ("GRAPH", "SERVICE"):
                    if self.keyword() == "SILENT":
                        self.take()
                    self.take()  # the graph or endpoint
                if kw != "UNION" or self.peek()[1] == "{":
                    self.group()
            elif kw == "FILTER":
                self.take()
                self.constraint()
            elif kw == "BIND":
                self.take()
                self.expression_in_parens()
            elif kw == "VALUES":
                self.take()
                self.values_block()
            else:
                self.triples(end="}")

    def triples(self, end: str) -> None:
        """subject predicate-object list, up to the ``.`` (or the group's end)."""
        self.term(subject=True)
        if self.peek()[1] in (".", end) and self.toks[self.i - 1][1] == "]":
            return  # `[ p o ] .`: a blank node property list alone
        self.predicate_objects(end)

    def predicate_objects(self, end: str) -> None:
        while True:
            self.predicate()
            self.term(subject=False)
            while self.peek()[1] == ",":
                self.take()
                self.term(subject=False)
            if self.peek()[1] != ";":
                return
            while self.peek()[1] == ";":
                self.take()
            if self.peek()[1] in (".", end, "]"):
                return

    def predicate(self) -> None:
        """A property path: alternatives of sequences of (inverse, modified) IRIs; a variable or ``!`` is unsure."""
        if self.peek()[0] == "var":
            raise _Unsure("a variable predicate")
        self.path()

    def path(self) -> None:
        self.path_sequence()
        while self.peek()[1] == "|":
            self.take()
            self.path_sequence()

    def path_sequence(self) -> None:
        self.path_element()
        while self.peek()[1] == "/":
            self.take()
            self.path_element()

    def path_element(self) -> None:
        if self.peek()[1] == "^":
            self.take()
        kind, tok = self.peek()
        if kind == "iri" or (kind == "word" and ":" in tok):
            self.read.add(self.iri(*self.take()))
        elif kind == "word" and tok == "a":
            self.take()
            self.read.add(RDF_TYPE)
        elif tok == "(":
            self.take()
            self.path()
            self.expect(")")
        elif tok == "!":
            raise _Unsure("a negated property set")
        else:
            raise _Unsure(f"unexpected {tok!r} in a predicate")
        if self.peek()[1] in ("*", "+", "?") and self.peek()[0] == "other":
            self.take()

    def term(self, subject: bool) -> None:
        kind, tok = self.peek()
        if kind in ("var", "iri", "string") or (kind == "word" and (":" in tok or tok in ("true", "false"))):
            self.take()
            if kind == "string" and self.peek()[1] in ("@", "^"):  # a language tag or a datatype
                if self.take()[1] == "^":
                    self.expect("^")
                self.take()
        elif kind == "word" and tok.startswith("_:"):
            self.take()
        elif tok in ("+", "-") or (kind == "other" and tok.isdigit()):
            self.number()
        elif tok == "[":
            self.take()
            if self.peek()[1] != "]":
                self.predicate_objects("]")
            self.expect("]")
        elif tok == "(":
            self.take()
            while self.peek()[1] != ")":
                self.term(subject=False)
            self.take()
        else:
            raise _Unsure(f"unexpected {tok!r} as a term")

    def number(self) -> None:
        if self.peek()[1] in ("+", "-"):
            self.take()
        # the guard's tokens give digits one by one; a '.' between digits is a decimal point (an exponent, "1e3",
        # leaves a word behind that no rule takes: unsure)
        while True:
            kind, tok = self.peek()
            if kind == "other" and tok.isdigit():
                self.take()
            elif tok == "." and (self.peek(1)[1][:1].isdigit()):
                self.take()
            else:
                return

    def values_block(self) -> None:
        if self.peek()[1] == "(":
            while self.take()[1] != ")":
                pass
        else:
            self.take()
        self.skip_braces()

    def skip_braces(self) -> None:
        """A ``{ ... }`` that holds no pattern to read (VALUES data, a CONSTRUCT template)."""
        self.expect("{")
        depth = 1
        while depth:
            tok = self.take()[1]
            depth += tok == "{"
            depth -= tok == "}"

    # -- expressions: skipped, but an EXISTS inside holds patterns --------------------------
    def constraint(self) -> None:
        if self.peek()[1] == "(":
            self.expression_in_parens()
        elif self.keyword() in ("EXISTS", "NOT"):
            self.exists()
        elif self.peek()[0] in ("word", "iri"):  # a function call: name(args)
            self.take()
            self.expression_in_parens()
        else:
            raise _Unsure("a malformed FILTER")

    def exists(self) -> None:
        if self.keyword() == "NOT":
            self.take()
        if self.keyword() != "EXISTS":
            raise _Unsure("NOT without EXISTS")
        self.take()
        self.group()

    def expression_in_parens(self) -> None:
        self.expect("(")
        depth = 1
        while depth:
            if self.keyword() == "EXISTS" or (self.keyword() == "NOT" and self.keyword(1) == "EXISTS"):
                self.exists()
                continue
            tok = self.take()[1]
            if tok == "{":
                raise _Unsure("a group inside an expression")
            depth += tok == "("
            depth -= tok == ")"


@functools.lru_cache(maxsize=4096)
def predicates_read(query: str, prefixes: tuple[tuple[str, str], ...] | None = None) -> frozenset[str] | None:
    """The IRIs of every predicate ``query`` can match, or None where it may match any (see the module).

    ``prefixes``: the prefixes the store declares for every query (default: the SDT's).

    >>> sorted(p.rsplit("#", 1)[1] for p in predicates_read("ASK { ?a sdt:holds ?o . FILTER NOT EXISTS { ?o sdt:isBroken true } }"))
    ['holds', 'isBroken']
    >>> predicates_read("ASK { ?s !sdt:distance ?o }") is None
    True
    """
    try:
        return frozenset(_Reader(query, dict(prefixes) if prefixes is not None else PREFIXES).query())
    except (_Unsure, IndexError):
        return None


__all__ = ["RDF_TYPE", "predicates_read"]
