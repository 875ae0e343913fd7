#!/usr/bin/env python3
"""Sizes of the library's rooms: lines of each source file outside its test modules, and the
functions longer than a limit, longest first. The figures step 11 judged the house by.

  python3 tools/sizes.py [SRC_FOLDER] [--files 900] [--functions 150]

Counts every line (blank and comment lines too) of a file except those of `#[cfg(test)]`
modules (and files named `tests.rs`, which hold a module's tests); a function's length runs from its `fn` line to its closing brace. Exits non-zero
when a file or a function is over its limit, so the limits can be held in CI.
"""
import os
import re
import sys


def strip_code(text):
    """The text with strings, chars and comments blanked (same length, newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == '"' or (c == "r" and re.match(r'r#*"', text[i:i + 4]) and
                          (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_"))):
            if c == "r":
                m = re.match(r'r(#*)"', text[i:])
                end = '"' + m.group(1)
                j = text.find(end, i + len(m.group(0)))
                j = n if j < 0 else j + len(end)
            else:
                j = i + 1
                while j < n and text[j] != '"':
                    j += 2 if text[j] == "\\" else 1
                j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "'" and re.match(r"'(\\.|[^\\'])'|'\\u\{[0-9a-fA-F]+\}'|'\\x..'", text[i:i + 12]):
            m = re.match(r"'(\\.|[^\\'])'|'\\u\{[0-9a-fA-F]+\}'|'\\x..'", text[i:i + 12])
            out.append(" " * len(m.group(0)))
            i += len(m.group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def block_end(code, open_at):
    """Index of the brace closing the one at `open_at`."""
    depth = 0
    for k in range(open_at, len(code)):
        if code[k] == "{":
            depth += 1
        elif code[k] == "}":
            depth -= 1
            if depth == 0:
                return k
    return len(code) - 1


def measure(path):
    text = open(path, encoding="utf-8").read()
    code = strip_code(text)
    line_of = lambda k: code.count("\n", 0, k)
    test_lines = set()
    for m in re.finditer(r"#\[cfg\(test\)\]\s*(pub(\([a-z]+\))?\s+)?mod\s+\w+\s*\{", code):
        end = block_end(code, m.end() - 1)
        test_lines.update(range(line_of(m.start()), line_of(end) + 1))
    lines = text.count("\n") + (0 if text.endswith("\n") else 1)
    functions = []
    for m in re.finditer(r"\bfn\s+(\w+)", code):
        if line_of(m.start()) in test_lines:
            continue
        brace = code.find("{", m.end())
        semi = code.find(";", m.end())
        if brace < 0 or (0 <= semi < brace):
            continue
        end = block_end(code, brace)
        functions.append((line_of(end) - line_of(m.start()) + 1, m.group(1), line_of(m.start()) + 1))
    return lines - len(test_lines), functions


def main():
    args = sys.argv[1:]
    def opt(name, default):
        if name in args:
            k = args.index(name)
            v = int(args[k + 1])
            del args[k:k + 2]
            return v
        return default
    file_limit, fn_limit = opt("--files", 900), opt("--functions", 150)
    root = args[0] if args else os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    files, long_fns = [], []
    for dp, _, names in os.walk(root):
        for f in names:
            # A test module in a file of its own (`#[cfg(test)] mod tests;`) is tests.
            if f.endswith(".rs") and f != "tests.rs":
                p = os.path.join(dp, f)
                n, fns = measure(p)
                rel = os.path.relpath(p, root)
                files.append((n, rel))
                long_fns += [(k, f"{rel}:{line} {name}") for k, name, line in fns if k > fn_limit]
    files.sort(reverse=True)
    long_fns.sort(reverse=True)
    print(f"{len(files)} files, {sum(n for n, _ in files)} lines outside test modules")
    print(f"largest files (limit {file_limit}):")
    for n, rel in files[:8]:
        print(f"  {n:5} {rel}{'  OVER' if n > file_limit else ''}")
    print(f"functions over {fn_limit} lines: {len(long_fns) or 'none'}")
    for n, where in long_fns:
        print(f"  {n:5} {where}")
    over = [f for f in files if f[0] > file_limit]
    sys.exit(1 if over or long_fns else 0)


if __name__ == "__main__":
    main()
