#!/usr/bin/env python3
"""Turns every C++ snippet of README.md into a source file, for the test readme_snippets.

The convention (README.md, "Library", says it too):

- A snippet is a fenced block opened by a line ```cpp (and closed by ```). Every such block is
  compiled, each as its own translation unit, against the library's targets (include folders of
  cannula::planning, calibration, io, environment and kinematics): a block must include what it
  uses itself. C++ shown in a README.md in any other way (indented, or under another fence tag) is
  not compiled, so C++ is only shown as ```cpp blocks.
- A block that defines `int main(` is a complete translation unit and is compiled as it stands.
- Any other block is a fragment: its preprocessor lines (#include ...) are the file's and stay at
  file scope, in order; every other line becomes, in order, the body of a function
  `void readme_snippet_N()`, which is compiled but never run. Every name a fragment uses that no
  header declares must be declared in the fragment.

`#line` directives map the generated lines back to README.md, so a compiler error names the
README's line.

Usage: readme_snippets.py README.md OUTDIR. Writes OUTDIR/readme_snippet_N.cpp (N = 1, 2, ... in
the order of the blocks), rewriting a file only when its text changes and removing stale ones,
and prints the files' paths separated by ';' (a CMake list). Exits 1 when README.md holds no
```cpp block or a block is not closed.
"""
import os
import re
import sys


def blocks(lines):
    """(first line number of the code, 1-based; the code's lines) for each ```cpp block."""
    out, current, start = [], None, 0
    for number, line in enumerate(lines, 1):
        stripped = line.strip()
        if current is None:
            if stripped == "```cpp":
                current, start = [], number + 1
        elif stripped.startswith("```"):
            out.append((start, current))
            current = None
        else:
            current.append(line)
    if current is not None:
        raise SystemExit(f"README.md:{start - 1}: ```cpp block not closed")
    return out


def source(readme, index, start, code):
    path = readme.replace("\\", "/")
    if any(re.match(r"\s*int\s+main\s*\(", line) for line in code):
        return f'#line {start} "{path}"\n' + "\n".join(code) + "\n"
    head, body = [], []
    for offset, line in enumerate(code):
        (head if line.lstrip().startswith("#") else body).append((start + offset, line))

    def numbered(pieces):
        text, expected = "", None
        for number, line in pieces:
            if number != expected:
                text += f'#line {number} "{path}"\n'
            text += line + "\n"
            expected = number + 1
        return text

    return (numbered(head) + f"\n[[maybe_unused]] void readme_snippet_{index}() {{\n" +
            numbered(body) + "}\n")


def main():
    if len(sys.argv) != 3:
        raise SystemExit("usage: readme_snippets.py README.md OUTDIR")
    readme, outdir = sys.argv[1], sys.argv[2]
    with open(readme, encoding="utf-8") as f:
        lines = f.read().splitlines()
    found = blocks(lines)
    if not found:
        raise SystemExit(f"{readme}: expected at least one ```cpp block, found none")
    os.makedirs(outdir, exist_ok=True)
    files = []
    for index, (start, code) in enumerate(found, 1):
        name = os.path.join(outdir, f"readme_snippet_{index}.cpp")
        text = source(readme, index, start, code)
        old = None
        if os.path.exists(name):
            with open(name, encoding="utf-8") as f:
                old = f.read()
        if old != text:
            with open(name, "w", encoding="utf-8") as f:
                f.write(text)
        files.append(name)
    for entry in os.listdir(outdir):
        path = os.path.join(outdir, entry)
        if re.fullmatch(r"readme_snippet_\d+\.cpp", entry) and path not in files:
            os.remove(path)
    sys.stdout.write(";".join(files))


if __name__ == "__main__":
    main()
