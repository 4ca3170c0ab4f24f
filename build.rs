//! Links the `kitchen-sim` binary as a position-dependent executable on Linux: a position-independent one
//! makes the dynamic loader apply about 37,000 relocations and copy the pages they touch at every start, a
//! third of a millisecond of the 2 ms that a `kitchen-sim plan` on the kitchen takes in all. The code is still
//! compiled position-independent (as every dependency is); only the final link differs.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os == "linux" {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
}
