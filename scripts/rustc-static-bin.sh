#!/usr/bin/env bash
# rustc wrapper for this workspace's own crates (.cargo/config.toml: build.rustc-workspace-wrapper).
#
# Links the `kitchen-sim` binary statically, against glibc's static libraries, when it is built for Linux with
# glibc and those libraries are installed (libc6-dev on Debian and Ubuntu, glibc-static on Fedora). A static
# binary starts without the dynamic loader: no shared libraries to map and bind, 0.3 to 0.4 ms less at every
# start, which is a fifth of a `kitchen-sim plan` on the kitchen. The binary calls no name-service function
# (no getaddrinfo, getpwnam, iconv), the ones a static glibc cannot serve.
#
# bash, not sh: dash drops environment variables whose names are not identifiers, such as the
# CARGO_BIN_EXE_kitchen-sim that the tests are compiled with.
#
# Everything else (the library, tests, build scripts, dependencies) is compiled as cargo asked, and where the
# static libraries are missing the binary is linked dynamically as before: nothing fails for want of them.
rustc="$1"
shift

case " $* " in
*" --crate-name kitchen_sim "*) ;;
*) exec "$rustc" "$@" ;;
esac
case " $* " in
*" --crate-type bin "*) ;;
*) exec "$rustc" "$@" ;;
esac

# The target: --target's value, or the compiler's host.
target=""
prev=""
for arg in "$@"; do
  case "$arg" in
  --target=*) target="${arg#--target=}" ;;
  esac
  if [ "$prev" = "--target" ]; then target="$arg"; fi
  prev="$arg"
done
if [ -z "$target" ]; then
  target=$("$rustc" -vV 2>/dev/null | sed -n 's/^host: //p')
fi
case "$target" in
*-linux-gnu) ;;
*) exec "$rustc" "$@" ;;
esac

# The C compiler that rustc links with must find glibc's static libc.
cc="${CC:-cc}"
libc_a=$("$cc" -print-file-name=libc.a 2>/dev/null) || libc_a=""
case "$libc_a" in
/*) [ -f "$libc_a" ] || exec "$rustc" "$@" ;;
*) exec "$rustc" "$@" ;;
esac

# relocation-model=static: a position-dependent static executable (rustc links it with -static, not
# -static-pie), so the start applies no relocations either.
exec "$rustc" "$@" -C target-feature=+crt-static -C relocation-model=static
