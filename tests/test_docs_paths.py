"""Every source path the docs name exists: docs/*.md, the README and the comments of conf/*.yaml
name files under models/, pipelines/, conf/, docs/, tests/ and benchmarks/ (placeholders such as
<name> or * are skipped). A moved module fails here rather than in a reader's hands."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PATH = re.compile(r"(?<![\w/.-])((?:models|pipelines|conf|docs|tests|benchmarks)/[\w./-]*\w)")


def _named_paths() -> list[tuple[str, int, str]]:
    files = [*sorted(ROOT.glob("docs/**/*.md")), ROOT / "README.md", *sorted(ROOT.glob("conf/**/*.yaml"))]
    out = []
    for f in files:
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if f.suffix == ".yaml":  # in conf/, only the comments are prose
                if "#" not in line:
                    continue
                line = line.split("#", 1)[1]
            for m in PATH.finditer(line):
                p = m.group(1)
                if not any(c in p for c in "<>*{}"):
                    out.append((str(f.relative_to(ROOT)), i, p))
    return out


def test_docs_name_paths():
    assert len(_named_paths()) > 20  # the scan finds the docs' references at all


def test_every_path_the_docs_name_exists():
    missing = [f"{f}:{i}: {p}" for f, i, p in _named_paths() if not (ROOT / p).exists()]
    assert not missing, "paths named in the docs that do not exist:\n" + "\n".join(missing)
