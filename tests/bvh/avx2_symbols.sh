#!/bin/sh
# The AVX2 kernels' object must define no symbol another file could share: the linker keeps one
# copy of each inline function or template instance (weak symbols), and if it kept the -mavx2
# copy, an SSE-only CPU would run AVX code outside the AVX2 path. Every weak symbol the object
# defines must therefore be of the simd::Avx2 tag (lib/src/bvh/kernels_avx2.cpp).
# Usage: avx2_symbols.sh NM OBJECT... (the core library's objects; kernels_avx2's is picked).
nm=$1
shift
obj=
for o in "$@"; do
  case "$o" in *kernels_avx2*) obj=$o ;; esac
done
[ -n "$obj" ] || { echo "no kernels_avx2 object among: $*"; exit 1; }
# DW.ref.__gxx_personality_v0: the exception personality's address, data, the same in every file.
weak=$("$nm" -C --defined-only "$obj" | awk '$2 ~ /^[WVu]$/ && $3 !~ /^DW\.ref\./ { $1 = ""; $2 = ""; print }')
[ -n "$weak" ] || { echo "$obj defines no weak symbol: expected the Avx2 packet kernels"; exit 1; }
bad=$(printf '%s\n' "$weak" | grep -v 'simd::Avx2')
if [ -n "$bad" ]; then
  echo "$obj defines weak symbols without the Avx2 tag (another file's copy could be replaced by this AVX one):"
  printf '%s\n' "$bad"
  exit 1
fi
echo "$(printf '%s\n' "$weak" | wc -l) weak symbols, all of the Avx2 tag"
