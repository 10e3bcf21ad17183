#!/usr/bin/env bash
# Set up realtime-dance on a Debian machine: system packages, a virtual environment in
# .venv, the package (editable) with its test tools. Safe to run again.
#
#   scripts/setup.sh            # everything
#   SKIP_APT=1 scripts/setup.sh # no apt-get (packages already there, or not root)
set -euo pipefail
cd "$(dirname "$0")/.."

# System packages. Decoding uses libsndfile, which the soundfile wheel bundles. Python
# itself is needed with venv and pip (skipped where a python3 that has both is on PATH,
# e.g. from pyenv). Blender is the judge of our BVH files in the tests (about 650 MB);
# SKIP_BLENDER=1 leaves it out, and the tests that need it then say they were skipped.
# Live audio goes through PortAudio (sounddevice); the tests play and record on a private
# PulseAudio daemon with a null sink (pulseaudio, paplay/parecord/pactl, and ALSA's pulse
# plugin so PortAudio's 'pulse' device reaches it). The window needs EGL/GLX from Mesa, and
# an X server without a screen (xvfb, xauth) where there is no display.
PYTHON_PACKAGES=(python3 python3-venv python3-pip)
TEST_PACKAGES=(blender)
AUDIO_PACKAGES=(libportaudio2 pulseaudio pulseaudio-utils libasound2-plugins espeak-ng)  # espeak-ng: speech for the beat-confidence test
GL_PACKAGES=(libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libglx-mesa0 xvfb xauth)

missing=()
if ! { python3 -m venv --help && python3 -m pip --version; } >/dev/null 2>&1; then
  missing+=("${PYTHON_PACKAGES[@]}")
fi
if [[ "${SKIP_BLENDER:-0}" != 1 ]] && ! command -v blender >/dev/null; then
  missing+=("${TEST_PACKAGES[@]}")
fi
for pkg in "${AUDIO_PACKAGES[@]}" "${GL_PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'ok installed'; then
    missing+=("$pkg")
  fi
done
if [[ ${#missing[@]} -gt 0 && "${SKIP_APT:-0}" != 1 ]]; then
  if command -v apt-get >/dev/null; then
    SUDO=""
    [[ $(id -u) == 0 ]] || SUDO="sudo"
    echo "setup: installing ${missing[*]} with apt-get"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
      "${missing[@]}" >/dev/null
  else
    echo "setup: no apt-get here; install ${missing[*]} yourself" >&2
  fi
fi

PYTHON=${PYTHON:-python3}
if [[ ! -x .venv/bin/python ]]; then
  echo "setup: creating .venv with $($PYTHON --version)"
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test,cluster]'
echo "setup: done; the command is .venv/bin/dance (try: .venv/bin/dance --help)"
