#!/usr/bin/env bash
# Print the path of a Python interpreter of version $1 (e.g. 3.11), or fail clearly.
set -u
want="$1"
for cand in "python$want" "$HOME/.pyenv/versions/$want"*/bin/"python$want" /root/.pyenv/versions/"$want"*/bin/"python$want" /usr/bin/"python$want" /usr/local/bin/"python$want"; do
  for exe in $cand; do
    if [ -x "$(command -v "$exe" 2>/dev/null)" ] && "$exe" -c "import sys; assert sys.version.startswith('$want')" 2>/dev/null; then
      command -v "$exe"; exit 0
    fi
  done
done
echo "error: Python $want is required (bpy for this Blender version needs it) but was not found; install it (e.g. 'pyenv install $want') and retry" >&2
exit 1
