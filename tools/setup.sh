#!/usr/bin/env bash
# One setup path for every command: .venv (Python 3.11) with the pinned requirements, the
# wheel CMake path fix, and a colcon build of ros2_ws. Each step is skipped when its inputs
# have not changed, so a re-run with nothing to do takes a few seconds.
set -uo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${HOP_VENV:-$root/.venv}"
ws="$root/ros2_ws"
log="${HOP_SETUP_LOG:-$root/.setup.log}"
python_bin="${PYTHON:-python3.11}"

fail() { echo "setup: $*" >&2; exit 1; }

[ "$(uname -s)-$(uname -m)" = "Linux-x86_64" ] || fail "needs Linux x86_64 (the ROS 2 wheels are manylinux x86_64); this is $(uname -s)-$(uname -m)"
command -v "$python_bin" >/dev/null 2>&1 || fail "Python 3.11 not found ('$python_bin' is not on PATH); install CPython 3.11 or set PYTHON=/path/to/python3.11"
"$python_bin" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null >/dev/null \
  || fail "'$python_bin' is Python $("$python_bin" -c 'import platform; print(platform.python_version())' 2>/dev/null || echo '(unknown version)'), not 3.11; set PYTHON=/path/to/python3.11"
command -v "${CMAKE:-cmake}" >/dev/null 2>&1 || fail "cmake not found ('${CMAKE:-cmake}'); install cmake >= 3.16 (Debian: apt-get install cmake)"
command -v "${CC:-cc}" >/dev/null 2>&1 || fail "no C compiler ('${CC:-cc}' not found); install one (Debian: apt-get install build-essential) or set CC"
command -v "${CXX:-c++}" >/dev/null 2>&1 || fail "no C++ compiler ('${CXX:-c++}' not found); install one (Debian: apt-get install build-essential) or set CXX"

first_error() { { grep -E '^ERROR' "$1" | grep -v 'is ignored'; grep -v '^\s*$' "$1" | tail -n 1; } | head -n 1 | cut -c1-200; }

hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -d' ' -f1; }

req_hash="$(hash_of "$root/requirements.txt" "$root/tools/setup.sh" "$root/tools/fix_wheel_cmake.py")"
if [ "$(cat "$venv/.hop-requirements" 2>/dev/null)" != "$req_hash" ]; then
  echo "setup: creating $venv and installing pinned requirements (log: $log)"
  : > "$log"
  if [ ! -x "$venv/bin/python" ]; then
    "$python_bin" -m venv "$venv" >>"$log" 2>&1 || fail "could not create the virtual environment $venv (see $log)"
  fi
  "$venv/bin/python" -m pip install --disable-pip-version-check -q -r "$root/requirements.txt" >>"$log" 2>&1 \
    || fail "could not install the pinned packages: $(first_error "$log") (full log: $log)"
  "$venv/bin/python" "$root/tools/fix_wheel_cmake.py" >>"$log" 2>&1 || fail "could not fix the wheels' CMake paths (see $log)"
  # An underlay marker like /opt/ros/<distro>'s: colcon chains it into install/setup.bash, so
  # sourcing the workspace puts the wheels' prefix on AMENT_PREFIX_PATH (ament_index finds
  # rclpy, std_msgs, ... and their .msg files).
  for shell in sh bash; do
    cat > "$venv/local_setup.$shell" <<UNDERLAY
case ":\${AMENT_PREFIX_PATH:-}:" in
  *":$venv:"*) ;;
  *) export AMENT_PREFIX_PATH="$venv\${AMENT_PREFIX_PATH:+:\$AMENT_PREFIX_PATH}" ;;
esac
UNDERLAY
  done
  echo "$req_hash" > "$venv/.hop-requirements"
  rm -f "$ws/install/.hop-sources"
fi

# --symlink-install links the Python sources and config/*.yaml into the install space, so only
# build inputs (manifests, setup files, interface definitions) and the names of the config
# files (a new or removed one changes the links) call for a rebuild.
# The ROS standard interface packages without a wheel (simulation_interfaces, tf2_msgs) have
# definition-compatible copies in src/interfaces; where an installed ROS 2 (an underlay on the
# caller's AMENT_PREFIX_PATH, e.g. /opt/ros/kilted) has the real package, that one is used and
# the copy is not built.
skip=()
for pkg in simulation_interfaces tf2_msgs; do
  IFS=':' read -r -a prefixes <<< "${AMENT_PREFIX_PATH:-}"
  for prefix in "${prefixes[@]}"; do
    case "$prefix" in ""|"$ws"/install*) continue ;; esac
    if [ -e "$prefix/share/ament_index/resource_index/packages/$pkg" ]; then skip+=("$pkg"); break; fi
  done
done
src_hash="$( (cd "$root" && { echo "skip: ${skip[*]:-}"; find src -type f \( -name package.xml -o -name setup.py -o -name setup.cfg \
  -o -name CMakeLists.txt -o -name '*.msg' -o -name '*.srv' -o -name '*.action' -o -path '*/resource/*' \) \
  | LC_ALL=C sort | xargs sha256sum; find config -name '*.yaml' | LC_ALL=C sort; }) | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$ws/install/.hop-sources" 2>/dev/null)" != "$src_hash" ]; then
  echo "setup: colcon build in $ws${skip[*]:+ (installed, not built: ${skip[*]})}"
  mkdir -p "$ws"
  (
    cd "$ws" || exit 1
    export PATH="$venv/bin:$PATH" CMAKE_PREFIX_PATH="$venv" AMENT_PREFIX_PATH="$venv"
    [ -n "${CMAKE:-}" ] && export CMAKE_COMMAND="$CMAKE"
    "$venv/bin/colcon" --log-base log build --base-paths ../src --symlink-install \
      ${skip[@]:+--packages-skip "${skip[@]}"} \
      --event-handlers console_direct- summary- \
      --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF
  ) >>"$log" 2>&1 || fail "colcon build failed in $ws: $(grep -E 'Error|error:' "$log" | tail -n 1 | cut -c1-200) (full log: $log)"
  echo "$src_hash" > "$ws/install/.hop-sources"
fi

# The Numba kernels compile on first use; doing it here keeps that out of the first run.
kernel_hash="$(hash_of "$root/src/hop_sim/hop_sim/model/overlap.py" "$root/src/hop_sim/hop_sim/model/overlap_scratch.py" \
  "$root/src/hop_sim/hop_sim/model/polygon.py" \
  "$root/src/hop_sim/hop_sim/model/separation.py" \
  "$root/src/hop_sim/hop_sim/model/contact.py" "$root/src/hop_sim/hop_sim/model/attitude.py" \
  "$root/src/hop_sim/hop_sim/sim/dynamics.py" "$root/src/hop_sim/hop_sim/sim/rhs.py" \
  "$root/src/hop_sim/hop_sim/sim/dopri.py" "$root/src/hop_sim/hop_sim/sim/placement.py" \
  "$root/src/hop_sim/hop_sim/sim/flight.py" "$root/src/hop_sim/hop_sim/sim/flight_events.py" \
  "$root/tools/warm_kernels.py" "$venv/.hop-requirements")"
if [ "$(cat "$venv/.hop-kernels" 2>/dev/null)" != "$kernel_hash" ]; then
  echo "setup: compiling the contact and dynamics kernels (Numba, once)"
  # Numba checks a cached kernel against its own file only, not against the kernels it calls
  # from other files: a changed kernel source drops every cached kernel.
  find "$root/src/hop_sim/hop_sim" -name '*.nbi' -delete -o -name '*.nbc' -delete
  PYTHONPATH="$root/src/hop_sim${PYTHONPATH:+:$PYTHONPATH}" "$venv/bin/python" "$root/tools/warm_kernels.py" >>"$log" 2>&1 \
    || fail "could not compile the contact kernels: $(tail -n 1 "$log" | cut -c1-200) (full log: $log)"
  echo "$kernel_hash" > "$venv/.hop-kernels"
fi

mkdir -p "$venv/bin"
cat > "$venv/bin/hop" <<SHIM
#!/usr/bin/env bash
# The hop command from the colcon install, with the workspace sourced when it is not already.
case ":\${AMENT_PREFIX_PATH:-}:" in
  *":$ws/install/hop_sim:"*) ;;
  *) source "$ws/install/setup.bash" ;;
esac
exec "$ws/install/hop_sim/lib/hop_sim/hop" "\$@"
SHIM
chmod +x "$venv/bin/hop"
echo "setup: ready (source .venv/bin/activate && source ros2_ws/install/setup.bash)"
