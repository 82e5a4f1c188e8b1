# Sourced by the project's own scripts (from the repository root): where the reference objects
# are. GGN_GSO_DIR / GGN_CMAP_DIR when set, else under GGN_SHARED_DATA (default ../shared/data,
# the development machines' layout). ggn-bench itself guesses nothing (ggn_bench/objects/config.py).
SHARED="${GGN_SHARED_DATA:-../shared/data}"
export GGN_GSO_DIR="${GGN_GSO_DIR:-$SHARED/objects/gso}" GGN_CMAP_DIR="${GGN_CMAP_DIR:-$SHARED/objects/cmap}"
