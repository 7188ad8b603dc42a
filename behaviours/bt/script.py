"""The subset of BehaviorTree.CPP's script language that therblig runs, parsed and evaluated safely.

``Script``, ``ScriptCondition``, ``Precondition`` and the pre/post-condition attributes
(``_skipIf``, ``_onSuccess``, ...) hold small programs over the blackboard.  They are tokenised,
parsed (a Pratt parser with BT.CPP's operator precedence) and evaluated here; nothing is ever
handed to Python's ``eval``.  A program outside the subset is refused when it is parsed, with
:class:`ScriptSyntaxError` naming the token and its column (1-based).

The subset (BT.CPP 4.10 reads every one of these the same way):

=======================  ========================================================================
construct                 meaning
=======================  ========================================================================
``42``, ``0x1F``, ``2.5``, ``1e-3``  integer (decimal or hex) and real numbers
``'text'``                a string (single quotes; no escapes, as in BT.CPP)
``true``, ``false``       booleans (numbers 1 and 0 in arithmetic)
``key``, ``@key``         a blackboard entry of the node's tree; ``@key`` the root tree's entry
                          (names are letters, digits and ``_``; a key with ``/`` cannot be named)
``a := e``                assign, creating the entry if it does not exist
``a = e``                 assign to an entry that must exist already
``a += e`` ``-=`` ``*=`` ``/=``  update an existing entry (``+=`` also appends to a string)
``+ - * /``               arithmetic on numbers (the result is a real number, as in BT.CPP);
                          ``+`` also joins two strings
``-x``, ``!x``            negation, logical not
``== != < <= > >=``       comparisons, chainable (``0 < x < 10``); a string compared with a number
                          is read as a number
``&&``, ``||``            logical and / or (both sides are evaluated, as in BT.CPP)
``c ? a : b``             conditional expression
``( )``                   grouping
``s1; s2``                statements, run in order; the value of the last is the result
=======================  ========================================================================

Refused (by name, at parse time): the bitwise operators ``& | ^ ~``, the concatenation operator
``..``, double-quoted strings, and any other character.  Identifiers are always blackboard keys
(BT.CPP's registered enums are not supported).  Run-time errors (an entry that does not exist,
a string where a number is needed) raise :class:`ScriptRuntimeError`, as BT.CPP throws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from common.errors import TherbligError

from .blackboard import ROOT, BlackboardError, Scope

__all__ = ["ScriptError", "ScriptSyntaxError", "ScriptRuntimeError", "Token", "tokenize", "parse", "Program",
           "run_script", "truthy", "REFUSED_TOKENS"]


class ScriptError(TherbligError):
    """A script that BehaviorTree.CPP's language subset cannot run."""


class ScriptSyntaxError(ScriptError, ValueError):
    """A script refused at parse time; ``token`` and ``column`` (1-based) say where."""

    def __init__(self, message: str, source: str, token: str, column: int) -> None:
        super().__init__(f"script {source!r}: {message} at column {column} (token {token!r})")
        self.source, self.token, self.column = source, token, column


class ScriptRuntimeError(ScriptError):
    """A script that parsed but cannot be evaluated on the current blackboard."""


REFUSED_TOKENS = {
    "&": "the bitwise and '&' is not supported",
    "|": "the bitwise or '|' is not supported",
    "^": "the bitwise xor '^' is not supported",
    "~": "the bitwise complement '~' is not supported",
    "..": "the concatenation operator '..' is not supported (use + between two strings)",
    '"': "double-quoted strings are not supported (BT.CPP strings use single quotes)",
}

_TWO = {"&&", "||", "==", "!=", "<=", ">=", ":=", "+=", "-=", "*=", "/="}
_ONE = set("+-*/!<>=?:();")


@dataclass(frozen=True)
class Token:
    kind: str  # "num", "str", "bool", "name", "op", "end"
    text: str
    column: int  # 1-based
    value: Any = None


def _ident_start(c: str) -> bool:
    return c.isascii() and (c.isalpha() or c in "_@")


def _ident_char(c: str) -> bool:
    return c.isascii() and (c.isalnum() or c == "_")


def tokenize(source: str) -> list[Token]:
    """The tokens of ``source``; anything outside the subset raises :class:`ScriptSyntaxError`."""
    if not isinstance(source, str):
        raise ScriptError(f"a script must be text, got {type(source).__name__}")
    tokens: list[Token] = []
    i, n = 0, len(source)

    def refuse(message: str, start: int, end: int) -> ScriptSyntaxError:
        return ScriptSyntaxError(message, source, source[start:end], start + 1)

    while i < n:
        c = source[i]
        if c in " \t\r\n":
            i += 1
            continue
        start = i
        if c == "'":
            j = source.find("'", i + 1)
            if j < 0:
                raise refuse("unterminated string", start, n)
            tokens.append(Token("str", source[i:j + 1], start + 1, source[i + 1:j]))
            i = j + 1
            continue
        if c.isdigit():
            if c == "0" and source[i + 1:i + 2] in ("x", "X"):
                j = i + 2
                while j < n and source[j] in "0123456789abcdefABCDEF":
                    j += 1
                if j == i + 2 or (j < n and (_ident_char(source[j]) or source[j] == ".")):
                    while j < n and (_ident_char(source[j]) or source[j] == "."):
                        j += 1
                    raise refuse("malformed hexadecimal number", start, j)
                tokens.append(Token("num", source[i:j], start + 1, int(source[i + 2:j], 16)))
                i = j
                continue
            j, real = i, False
            while j < n and source[j].isdigit():
                j += 1
            if j < n and source[j] == "." and source[j + 1:j + 2] != ".":
                if source[j + 1:j + 2].isdigit():
                    real, j = True, j + 1
                    while j < n and source[j].isdigit():
                        j += 1
                else:
                    k = j + 1
                    while k < n and (_ident_char(source[k]) or source[k] == "."):
                        k += 1
                    raise refuse("incomplete real number", start, k)
            if j < n and source[j] in "eE":
                k = j + 1
                if k < n and source[k] in "+-":
                    k += 1
                if k >= n or not source[k].isdigit():
                    raise refuse("malformed exponent", start, k)
                while k < n and source[k].isdigit():
                    k += 1
                real, j = True, k
            if j < n and _ident_start(source[j]):
                k = j
                while k < n and _ident_char(source[k]):
                    k += 1
                raise refuse("a number followed by letters", start, k)
            text = source[i:j]
            tokens.append(Token("num", text, start + 1, float(text) if real else int(text)))
            i = j
            continue
        if _ident_start(c):
            j = i + 1
            while j < n and _ident_char(source[j]):
                j += 1
            text = source[i:j]
            if text in ("true", "false"):
                tokens.append(Token("bool", text, start + 1, text == "true"))
            else:
                if text == "@":
                    raise refuse("'@' must be followed by a key name", start, j)
                tokens.append(Token("name", text, start + 1, text))
            i = j
            continue
        two = source[i:i + 2]
        if two in REFUSED_TOKENS:
            raise refuse(REFUSED_TOKENS[two], start, i + 2)
        if two in _TWO:
            tokens.append(Token("op", two, start + 1))
            i += 2
            continue
        if c in REFUSED_TOKENS:
            raise refuse(REFUSED_TOKENS[c], start, i + 1)
        if c in _ONE:
            tokens.append(Token("op", c, start + 1))
            i += 1
            continue
        raise refuse("unexpected character", start, i + 1)
    tokens.append(Token("end", "", n + 1))
    return tokens


# -- syntax tree -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Const:
    value: Any


@dataclass(frozen=True)
class Name:
    key: str


@dataclass(frozen=True)
class Unary:
    op: str
    operand: Any


@dataclass(frozen=True)
class Binary:
    op: str
    left: Any
    right: Any


@dataclass(frozen=True)
class Compare:
    ops: tuple[str, ...]
    operands: tuple[Any, ...]


@dataclass(frozen=True)
class Ternary:
    condition: Any
    then: Any
    otherwise: Any


@dataclass(frozen=True)
class Assign:
    op: str
    key: str
    value: Any


_ASSIGN = {":=", "=", "+=", "-=", "*=", "/="}
_COMPARE = {"==", "!=", "<", "<=", ">", ">="}
_ASSIGN_BP, _TERNARY_BP, _COMPARE_BP, _PREFIX_BP = 2, 4, 10, 20
_BINARY_BP = {"||": 6, "&&": 8, "+": 16, "-": 16, "*": 18, "/": 18}


def _left_bp(tok: Token) -> int:
    if tok.kind != "op":
        return -1
    if tok.text in _ASSIGN:
        return _ASSIGN_BP
    if tok.text == "?":
        return _TERNARY_BP
    if tok.text in _COMPARE:
        return _COMPARE_BP
    return _BINARY_BP.get(tok.text, -1)


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source
        self.tokens = tokenize(source)
        self.i = 0

    def peek(self) -> Token:
        return self.tokens[self.i]

    def advance(self) -> Token:
        tok = self.tokens[self.i]
        if tok.kind != "end":
            self.i += 1
        return tok

    def error(self, message: str, tok: Token) -> ScriptSyntaxError:
        return ScriptSyntaxError(message, self.source, tok.text or "end of script", tok.column)

    def expect(self, text: str, message: str) -> Token:
        tok = self.peek()
        if tok.kind != "op" or tok.text != text:
            raise self.error(message, tok)
        return self.advance()

    def statements(self) -> tuple[Any, ...]:
        out = []
        while self.peek().kind != "end":
            if self.peek().kind == "op" and self.peek().text == ";":
                self.advance()
                continue
            out.append(self.expr(0))
            tok = self.peek()
            if tok.kind == "op" and tok.text != ";":  # e.g. a stray ')' or ':'
                raise self.error("unexpected token after a statement", tok)
        if not out:
            raise ScriptSyntaxError("the script is empty", self.source, "", 1)
        return tuple(out)

    def prefix(self) -> Any:
        tok = self.advance()
        if tok.kind in ("num", "str", "bool"):
            return Const(tok.value)
        if tok.kind == "name":
            return Name(tok.value)
        if tok.kind == "op" and tok.text in ("-", "!"):
            return Unary(tok.text, self.expr(_PREFIX_BP))
        if tok.kind == "op" and tok.text == "(":
            inner = self.expr(0)
            self.expect(")", "expected ')'")
            return inner
        raise self.error("expected a value", tok)

    def expr(self, min_bp: int) -> Any:
        left = self.prefix()
        while True:
            tok = self.peek()
            lbp = _left_bp(tok)
            if lbp < 0 or lbp < min_bp:
                return left
            if tok.text in _ASSIGN:
                if not isinstance(left, Name):
                    raise self.error("the left side of an assignment must be a blackboard key", tok)
                self.advance()
                return Assign(tok.text, left.key, self.expr(0))
            if tok.text == "?":
                self.advance()
                then = self.expr(0)
                self.expect(":", "expected ':' of a conditional expression")
                return Ternary(left, then, self.expr(_TERNARY_BP))
            if tok.text in _COMPARE:
                ops, operands = [], [left]
                while self.peek().kind == "op" and self.peek().text in _COMPARE:
                    ops.append(self.advance().text)
                    operands.append(self.expr(_COMPARE_BP + 1))
                left = Compare(tuple(ops), tuple(operands))
                continue
            self.advance()
            left = Binary(tok.text, left, self.expr(lbp + 1))


# -- evaluation ---------------------------------------------------------------------------------
def _is_number(v: Any) -> bool:
    return isinstance(v, (bool, int, float)) or (hasattr(v, "dtype") and getattr(v, "shape", None) == ()
                                                 and v.dtype.kind in "biuf")


def _to_number(v: Any, what: str) -> float:
    if _is_number(v):
        return float(v)
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            raise ScriptRuntimeError(f"{what}: the string {v!r} is not a number") from None
    raise ScriptRuntimeError(f"{what}: {type(v).__name__} is not a number")


def truthy(v: Any) -> bool:
    """BT.CPP's cast to bool: numbers are true when non-zero; strings 'true'/'false'/'1'/'0'."""
    if _is_number(v):
        return float(v) != 0.0
    if isinstance(v, str):
        if v in ("true", "True", "TRUE", "1"):
            return True
        if v in ("false", "False", "FALSE", "0"):
            return False
        raise ScriptRuntimeError(f"the string {v!r} is not a boolean")
    raise ScriptRuntimeError(f"a {type(v).__name__} is not a boolean")


def _divide(a: float, b: float) -> float:
    if b != 0.0:
        return a / b
    return math.nan if a == 0.0 or math.isnan(a) else math.copysign(math.inf, a) * math.copysign(1.0, b)


def _arith(op: str, a: Any, b: Any) -> Any:
    if _is_number(a) and _is_number(b):
        x, y = float(a), float(b)
        if op == "+":
            return x + y
        if op == "-":
            return x - y
        if op == "*":
            return x * y
        if op == "/":
            return _divide(x, y)
        if op == "&&":
            return truthy(x) and truthy(y)
        if op == "||":
            return truthy(x) or truthy(y)
    if op == "+" and isinstance(a, str) and isinstance(b, str):
        return a + b
    raise ScriptRuntimeError(f"operation {op!r} is not permitted between {type(a).__name__} and {type(b).__name__}")


def _compare(op: str, a: Any, b: Any) -> bool:
    if isinstance(a, str) and isinstance(b, str):
        x, y = a, b
    elif (_is_number(a) or isinstance(a, str)) and (_is_number(b) or isinstance(b, str)):
        x, y = _to_number(a, f"comparison {op!r}"), _to_number(b, f"comparison {op!r}")
    else:
        raise ScriptRuntimeError(f"cannot compare {type(a).__name__} with {type(b).__name__}")
    return {"==": x == y, "!=": x != y, "<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y}[op]


def _store_into(existing: Any, value: Any, key: str) -> Any:
    """The value an assignment stores, converted to the entry's type as BT.CPP's copyInto does."""
    if existing is None:
        return value
    if isinstance(existing, bool):
        if _is_number(value) and float(value) in (0.0, 1.0):
            return bool(value)
        if isinstance(value, str):
            return truthy(value)  # 'true'/'false'/'1'/'0', as BT.CPP's bool converter reads them
    elif isinstance(existing, int) and _is_number(value):
        if float(value).is_integer():
            return int(value)
        raise ScriptRuntimeError(f"entry {key!r} holds an integer; {value!r} would be truncated")
    elif isinstance(existing, float) and _is_number(value):
        return float(value)
    elif _is_number(existing) and isinstance(value, str):
        return _store_into(existing, _to_number(value, f"assigning to {key!r}"), key)
    elif isinstance(existing, str) and isinstance(value, str):
        return value
    elif type(existing) is type(value):
        return value
    if _is_number(existing) and isinstance(value, str):
        return _store_into(existing, _to_number(value, f"assigning to {key!r}"), key)
    raise ScriptRuntimeError(f"entry {key!r} holds a {type(existing).__name__}; cannot assign a {type(value).__name__}")


class Program:
    """A parsed script: ``run(scope)`` evaluates its statements and returns the last value."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.statements = _Parser(source).statements()

    def __repr__(self) -> str:
        return f"Program({self.source!r})"

    def keys(self) -> set[str]:
        """Every blackboard key the program names (read or written)."""
        found: set[str] = set()

        def walk(node: Any) -> None:
            if isinstance(node, Name):
                found.add(node.key)
            elif isinstance(node, Assign):
                found.add(node.key)
                walk(node.value)
            elif isinstance(node, Unary):
                walk(node.operand)
            elif isinstance(node, Binary):
                walk(node.left), walk(node.right)
            elif isinstance(node, Compare):
                for o in node.operands:
                    walk(o)
            elif isinstance(node, Ternary):
                walk(node.condition), walk(node.then), walk(node.otherwise)

        for s in self.statements:
            walk(s)
        return found

    def run(self, scope: Scope = ROOT) -> Any:
        result = None
        try:
            for statement in self.statements:
                result = self._eval(statement, scope)
        except BlackboardError as exc:
            raise ScriptRuntimeError(f"script {self.source!r}: {exc}") from None
        except ScriptRuntimeError as exc:
            raise ScriptRuntimeError(f"script {self.source!r}: {exc}") from None
        return result

    def _eval(self, node: Any, scope: Scope) -> Any:
        if isinstance(node, Const):
            return node.value
        if isinstance(node, Name):
            if not scope.exists(node.key):
                raise ScriptRuntimeError(f"variable not found: {node.key}")
            value = scope.get(node.key)
            if value is None:
                raise ScriptRuntimeError(f"variable {node.key} is not initialised")
            return value
        if isinstance(node, Unary):
            v = self._eval(node.operand, scope)
            if node.op == "!":
                if isinstance(v, str):
                    raise ScriptRuntimeError("invalid operator '!' for a string")
                return not truthy(v)
            if not _is_number(v):
                raise ScriptRuntimeError(f"invalid operator '-' for a {type(v).__name__}")
            return -float(v)
        if isinstance(node, Binary):
            return _arith(node.op, self._eval(node.left, scope), self._eval(node.right, scope))
        if isinstance(node, Compare):
            left = self._eval(node.operands[0], scope)
            result = True
            for op, operand in zip(node.ops, node.operands[1:]):
                right = self._eval(operand, scope)
                if result and not _compare(op, left, right):
                    result = False
                left = right
            return result
        if isinstance(node, Ternary):
            branch = node.then if truthy(self._eval(node.condition, scope)) else node.otherwise
            return self._eval(branch, scope)
        if isinstance(node, Assign):
            return self._assign(node, scope)
        raise ScriptRuntimeError(f"cannot evaluate {node!r}")  # pragma: no cover - parser builds only the above

    def _assign(self, node: Assign, scope: Scope) -> Any:
        exists = scope.exists(node.key)
        if not exists and node.op != ":=":
            raise ScriptRuntimeError(f"the blackboard entry [{node.key}] doesn't exist yet; "
                                     "use the operator [:=] to create it")
        value = self._eval(node.value, scope)
        existing = scope.get(node.key) if exists else None
        if node.op in (":=", "="):
            stored = _store_into(existing, value, node.key)
        else:
            if existing is None:
                raise ScriptRuntimeError(f"entry {node.key!r} is not initialised; {node.op} needs a value")
            op = node.op[0]
            if _is_number(value):
                if not _is_number(existing):
                    raise ScriptRuntimeError(f"operator {node.op} cannot be used with a {type(existing).__name__}")
                stored = _store_into(existing, _arith(op, existing, value), node.key)
            elif isinstance(value, str) and op == "+" and isinstance(existing, str):
                stored = existing + value
            else:
                raise ScriptRuntimeError(f"operator {node.op} is not supported for {type(value).__name__}")
        scope.set(node.key, stored)
        return stored


def parse(source: str) -> Program:
    """Parse ``source``; raises :class:`ScriptSyntaxError` for anything outside the subset."""
    return Program(source)


def run_script(source: str, scope: Scope = ROOT) -> Any:
    """Parse and run ``source`` in ``scope`` (a convenience; nodes parse once and keep the Program)."""
    return parse(source).run(scope)
