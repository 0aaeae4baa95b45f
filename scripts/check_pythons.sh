#!/bin/sh
# The README's first command on the oldest and the newest supported Python
# (pyenv's 3.10 and 3.13 by default, PYTHONS="3.10 3.13" to choose), each in
# a fresh virtual environment over a copy of this checkout's files, and the
# oldest unsupported one (3.9) refused by pip at the install.
#
#   sh scripts/check_pythons.sh          # about 5 minutes per Python
#
# Prints, per Python, the case's first lines or the step that failed; exits
# non-zero if any supported Python fails or 3.9 is not refused.
set -u
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PYTHONS=${PYTHONS:-"3.10 3.13"}
PYENV_ROOT=${PYENV_ROOT:-$(pyenv root)}
status=0

find_python() {  # the newest installed pyenv patch release of $1
    version=$(ls "$PYENV_ROOT/versions" | grep -E "^$1\.[0-9]+$" | sort -t. -k3 -n | tail -1)
    [ -n "$version" ] && echo "$PYENV_ROOT/versions/$version/bin/python"
}

copy_checkout() {  # the checkout's files as they are now (tracked and new), without build/ or results/
    mkdir -p "$1"
    (cd "$ROOT" && git ls-files -co --exclude-standard -z | xargs -0 tar -cf -) | tar -xf - -C "$1"
}

for v in $PYTHONS; do
    python=$(find_python "$v") || { echo "Python $v: not installed under $PYENV_ROOT"; status=1; continue; }
    work=$(mktemp -d)
    copy_checkout "$work/src"
    "$python" -m venv "$work/venv"
    echo "Python $v ($("$work/venv/bin/python" --version)): pip install -e . && python build_fmus.py && python cosim/run.py case2"
    if (cd "$work/src" && . "$work/venv/bin/activate" && pip install -q -e . >"$work/pip.log" 2>&1 \
            && python build_fmus.py >"$work/build.log" 2>&1 && python cosim/run.py case2 >"$work/run.log" 2>&1); then
        sed -n '1,4p' "$work/run.log"
    else
        echo "  FAILED; the logs:"; tail -n 5 "$work"/*.log; status=1
    fi
    rm -rf "$work"
done

python39=$(find_python 3.9) && {
    work=$(mktemp -d)
    copy_checkout "$work/src"
    "$python39" -m venv "$work/venv"
    if (cd "$work/src" && "$work/venv/bin/pip" install -q -e . >"$work/pip.log" 2>&1); then
        echo "Python 3.9: installed, but pyproject.toml says it is not supported"; status=1
    else
        echo "Python 3.9: refused, as it should be: $(grep '^ERROR' "$work/pip.log" | tail -n 1 | cut -c1-160)"
    fi
    rm -rf "$work"
}
exit $status
