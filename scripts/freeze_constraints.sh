#!/usr/bin/env bash
# Write constraints.txt: the exact versions installed in .venv (the stack dvc.lock is made with).
# run.sh installs with `-c constraints.txt`, so a fresh machine gets the same stack, and the same bytes.
# Rerun after changing a dependency in pyproject.toml (and install it first: ./run.sh shell true).
set -euo pipefail
cd "$(dirname "$0")/.."
{
  echo "# Exact stack of .venv, written by scripts/freeze_constraints.sh (Python $(.venv/bin/python -c 'import platform; print(platform.python_version())'), $(uname -m))."
  echo "# pip install -e '.[all,dev]' -c constraints.txt   (run.sh does this)"
  .venv/bin/python -m pip freeze --exclude-editable --all | grep -vE '^(-e |efm==|pip==|setuptools==|wheel==)' | LC_ALL=C sort -f
} > constraints.txt
echo "wrote constraints.txt ($(grep -vc '^#' constraints.txt) packages)"
