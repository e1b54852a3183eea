//! The README's example of the `dynamics` crate is a doctest: its text must be the first
//! example of the crate documentation (`src/lib.rs`), which `cargo test` runs.

#[test]
fn the_readme_example_is_the_crate_doctest() {
    let root = env!("CARGO_MANIFEST_DIR");
    let readme = std::fs::read_to_string(format!("{root}/../README.md")).unwrap();
    let section = readme
        .find("## Your own system: the `dynamics` crate")
        .expect("the README's dynamics section");
    let start = readme[section..].find("```rust\n").unwrap() + section + "```rust\n".len();
    let end = readme[start..].find("```\n").unwrap() + start;
    let example = &readme[start..end];
    assert!(example.contains("Lyapunov::new(&Rossler)"), "{example}");

    let lib = std::fs::read_to_string(format!("{root}/src/lib.rs")).unwrap();
    let docs: String = lib
        .lines()
        .filter_map(|l| l.strip_prefix("//!"))
        .map(|l| format!("{}\n", l.strip_prefix(' ').unwrap_or(l)))
        .collect();
    let first = docs.find("```\n").unwrap() + "```\n".len();
    let doctest = &docs[first..];
    assert!(
        doctest.starts_with(example),
        "README.md's example differs from the first doctest of dynamics/src/lib.rs:\n{example}"
    );
}
