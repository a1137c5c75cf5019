#!/usr/bin/env bash
# Build the package with colcon, as a ROS 2 user would, and check the installed layout
# that `ros2 run` / `ros2 launch` / ament_index rely on; then check that a plain
# `pip install .` puts the same executables on PATH:
#
#   bash scripts/check_colcon_layout.sh
#
# colcon (colcon-common-extensions, colcon-ros, catkin-pkg, all on PyPI) goes into a
# throw-away venv; the build happens in a temporary workspace, so the source tree and the
# project venv are left as they were (apart from the git-ignored build/ and *.egg-info that
# setuptools writes next to setup.py).
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PKG=singular_filter
EXECUTABLES=(filter_node simulator_node scripted_teleop singular_filter_demo reproduce_paper)
if [[ -z "${PYTHON:-}" ]]; then
    if command -v python3.11 >/dev/null 2>&1; then PYTHON=python3.11; else PYTHON=python3; fi
fi

work="$(mktemp -d -t colcon_check.XXXXXX)"
trap 'rm -rf "$work"' EXIT

"$PYTHON" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q colcon-common-extensions colcon-ros catkin-pkg \
    2>&1 | { grep -v -e 'is ignored' || true; }

mkdir -p "$work/ws"
if ! (cd "$work/ws" && "$work/venv/bin/colcon" --log-base "$work/ws/log" build \
        --base-paths "$REPO" --build-base "$work/ws/build" --install-base "$work/ws/install" \
        >"$work/build.log" 2>&1); then
    cat "$work/build.log" >&2
    echo "colcon layout check: FAILED (colcon build failed)" >&2
    exit 1
fi

prefix="$work/ws/install/$PKG"
failures=0
check() {  # check <test-flag> <path> <what>
    if ! test "$1" "$2"; then
        echo "  missing: $3 ($2)" >&2
        failures=$((failures + 1))
    fi
}
for exe in "${EXECUTABLES[@]}"; do
    check -x "$prefix/lib/$PKG/$exe" "executable for ros2 run"
done
check -f "$prefix/share/$PKG/package.xml" "package.xml"
check -f "$prefix/share/ament_index/resource_index/packages/$PKG" "ament index marker"
for src in "$REPO"/config/*.yaml "$REPO"/$PKG/core/models/*.urdf; do
    [[ -e "$src" ]] || continue
    rel="${src#"$REPO"/}"
    case "$rel" in
        config/*) check -f "$prefix/share/$PKG/$rel" "installed config" ;;
        *) check -f "$prefix/share/$PKG/models/$(basename "$src")" "installed URDF"
           site="$(find "$prefix/lib" -path "*/site-packages/$PKG/core/models/$(basename "$src")" | head -1)"
           check -f "${site:-/nonexistent}" "URDF as package data" ;;
    esac
done

# The installed entry points must import: run one with the installed package on PYTHONPATH.
site_dir="$(dirname "$(find "$prefix/lib" -type d -path "*/site-packages/$PKG" | head -1)")"
if ! PYTHONPATH="$site_dir" "$work/venv/bin/python" -c \
        "import $PKG.core.models as m; [m.builtin_urdf_path(n) for n in m.BUILTIN_MODELS]"; then
    echo "  installed package cannot find its built-in URDFs" >&2
    failures=$((failures + 1))
fi

# A plain `pip install .` must still put the executables on the venv's PATH: setup.cfg's
# [install] install_scripts applies to `setup.py install` (what colcon runs), while pip
# builds a wheel, whose console scripts pip itself writes to bin/.
"$work/venv/bin/python" -m pip install -q --no-deps "$REPO" 2>&1 | { grep -v -e 'is ignored' || true; }
for exe in "${EXECUTABLES[@]}"; do
    check -x "$work/venv/bin/$exe" "console script after pip install ."
done

# And the installed executables run as `ros2 run` would start them (with the project venv's
# interpreter, which has rclpy): a bad script name must give the teleop's own error message.
VENV="${SINGULAR_FILTER_VENV:-$REPO/.venv}"
if [[ -x "$VENV/bin/python" ]] && "$VENV/bin/python" -c 'import rclpy' >/dev/null 2>&1; then
    # (from $work: python -c puts the current directory first on sys.path)
    loaded="$(cd "$work" && PYTHONPATH="$site_dir" "$VENV/bin/python" -c "import $PKG; print($PKG.__file__)")"
    case "$loaded" in
        "$prefix"/*) ;;
        *) echo "  the installed package is shadowed by $loaded" >&2; failures=$((failures + 1)) ;;
    esac
    set +e
    out="$(cd "$work" && PYTHONPATH="$site_dir" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST "$VENV/bin/python" \
        "$prefix/lib/$PKG/scripted_teleop" --ros-args -p script:=no_such_script 2>&1)"
    rc=$?
    set -e
    if [[ $rc -ne 2 || "$out" != *"is not one of"* ]]; then  # one FATAL line, exit 2
        echo "  installed scripted_teleop did not run as expected (exit $rc): $out" >&2
        failures=$((failures + 1))
    fi
else
    echo "  (no project venv with rclpy at $VENV: skipped running the installed executables)"
fi

if (( failures )); then
    echo "colcon layout check: FAILED ($failures problems)" >&2
    exit 1
fi
echo "colcon layout check: OK (${#EXECUTABLES[@]} executables in lib/$PKG and, after pip install, in bin/; package.xml, config, URDFs, ament index)"
