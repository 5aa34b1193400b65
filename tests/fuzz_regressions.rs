//! The fuzz target's check (`fuzz/check.rs`) on hostile scenes written by hand and on
//! inputs from the fuzzer (`tests/data/fuzz/`: `gen_*` are corpus entries of a 300 s run,
//! 15,205 inputs, no crash; a crash it finds goes there as `crash_*`), so they keep
//! passing without nightly or cargo-fuzz.

#[path = "../fuzz/check.rs"]
mod check;

const HOSTILE: &[&str] = &[
    "",
    "(",
    "()",
    "(fluid: ())",
    "(fluid: (spacing: NaN, blocks: []), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: inf, blocks: []), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: -0.0, blocks: []), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 1e-30, blocks: [(min: (0,0,0), max: (1,1,1))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (1e38,1e38,1e38))]), container: (min: (0,0,0), max: (1e38,1e38,1e38)))",
    "(fluid: (spacing: 0.1, blocks: [(min: (1,1,1), max: (0,0,0))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.1, blocks: []), container: (min: (1,1,1), max: (0,0,0)))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)), gravity: (NaN, 0, 0))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)), time: (cfl: 0, dt_min: 1, dt_max: 0))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)), solver: Wcsph(speed_of_sound: 0))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)), solver: Dfsph(max_iterations: 0))",
    "(fluid: (spacing: 0.1, support_factor: 1e9, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.1, rest_density: 0, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.1, shapes: [(shape: (kind: Mesh(path: \"/etc/passwd\")))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.1, shapes: [(shape: (kind: Mesh(path: \"../../../../etc/hostname.obj\")))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.1, shapes: [(shape: (kind: Sphere(radius: 0.2), scale: 0, translation: (0.5,0.5,0.5)))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.05, shapes: [(shape: (kind: Torus(major_radius: 0.1, minor_radius: 1e30), translation: (0.5,0.5,0.5)))]), container: (min: (0,0,0), max: (1,1,1)))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)),
      control: (spacing: 0.1, source: (kind: Sphere(radius: 0.2), translation: (0.3,0.3,0.3)), targets: []))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)),
      control: (spacing: 0.1, radius: 1e20, source: (kind: Sphere(radius: 0.2), translation: (0.3,0.3,0.3)),
                targets: [(kind: Sphere(radius: 0.2), translation: (0.6,0.6,0.6))]))",
    "(fluid: (spacing: 0.1, blocks: [(min: (0,0,0), max: (0.5,0.5,0.5))]), container: (min: (0,0,0), max: (1,1,1)),
      control: (spacing: 0.1, attraction: On((weight: 3e38, scaling: FillDensity(mu: 1e-38))),
                source: (kind: Sphere(radius: 0.2), translation: (0.3,0.3,0.3)),
                targets: [(kind: Sphere(radius: 0.2), translation: (0.6,0.6,0.6))]))",
];

#[test]
fn hostile_scenes_are_refused_or_run_without_panicking() {
    for (k, text) in HOSTILE.iter().enumerate() {
        eprintln!("case {k}");
        check::check(text);
    }
}

#[test]
fn bundled_scenes_pass_the_fuzz_check_and_their_mutations_too() {
    // The seeds of the fuzz corpus, and each cut at a few places (truncated input).
    let mut files: Vec<_> = std::fs::read_dir("scenes")
        .unwrap()
        .chain(std::fs::read_dir("scenes/paper").unwrap())
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "ron"))
        .collect();
    files.sort();
    assert!(files.len() > 10);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for cut in [text.len() / 3, text.len() / 2, text.len() - 2] {
            let mut c = cut;
            while !text.is_char_boundary(c) {
                c -= 1;
            }
            check::check(&text[..c]);
        }
    }
}

#[test]
fn inputs_from_the_fuzzer_still_pass() {
    let mut n = 0;
    for e in std::fs::read_dir("tests/data/fuzz").unwrap().flatten() {
        let bytes = std::fs::read(e.path()).unwrap();
        if let Ok(text) = std::str::from_utf8(&bytes) {
            eprintln!("{}", e.path().display());
            check::check(text);
            n += 1;
        }
    }
    assert!(n >= 10, "only {n} fuzzer inputs in tests/data/fuzz");
}
