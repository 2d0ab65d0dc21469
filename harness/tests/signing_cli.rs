//! `--mavlink-signing-key FILE` and a scene's `[bench] signing_key_file` on the command
//! line: a bad key file (empty, several lines, not UTF-8, missing, a directory) exits 2
//! on `run`, `serve` and `suite` before anything starts, naming where the file was given,
//! its path and what is wrong; `serve` signs only a vehicle link it opens.

use std::path::Path;
use std::process::Command;

fn corpus_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../bench/tests/bad_input")
}

#[test]
fn a_bad_signing_key_file_exits_2_naming_the_file_and_what_is_wrong() {
    let dir = std::env::temp_dir().join(format!("skybench-cli-signing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let empty = dir.join("empty.key");
    std::fs::write(&empty, "\n").expect("write");
    let two = dir.join("two-lines.key");
    std::fs::write(&two, "one\ntwo\n").expect("write");
    let binary = dir.join("binary.key");
    std::fs::write(&binary, [0xff, 0xfe, 0x00]).expect("write");
    let scene = corpus_dir().join("../../../scenes/paper/fig14-short.toml");
    let cases = [
        (empty, "empty"),
        (two, "more than one line"),
        (binary, "not UTF-8"),
        (dir.join("missing.key"), "not found"),
        (dir.clone(), "not a regular file"),
    ];
    for (key, what) in &cases {
        for verb in [
            &["run", "--fsw", "true"][..],
            &["serve", "--mavlink", "udpin:127.0.0.1:0", "--duration", "1"],
            &["suite", "--fsw", "true"],
        ] {
            let out = Command::new(env!("CARGO_BIN_EXE_skybench"))
                .args(&verb[..1])
                .arg(&scene)
                .args(&verb[1..])
                .arg("--mavlink-signing-key")
                .arg(key)
                .output()
                .expect("run skybench");
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{verb:?} {key:?}: {stderr}");
            assert!(
                stderr.contains(&key.display().to_string()) && stderr.contains(what),
                "{verb:?} {key:?}: {stderr}"
            );
            assert!(!stderr.contains("panicked"), "{stderr}");
        }
    }
    // A scene's own key file, bad: the run names the scene's key and the file.
    let base = std::fs::read_to_string(&scene).expect("fig14");
    let signed = dir.join("signed.toml");
    std::fs::write(
        &signed,
        format!("{base}\n[bench]\nsigning_key_file = \"empty.key\"\n"),
    )
    .expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_skybench"))
        .arg("run")
        .arg(&signed)
        .args(["--fsw", "true"])
        .output()
        .expect("run skybench");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("[bench] signing_key_file")
            && stderr.contains(&dir.join("empty.key").display().to_string())
            && stderr.contains("empty"),
        "{stderr}"
    );
    // serve signs only a vehicle link it opens.
    let good = dir.join("good.key");
    std::fs::write(&good, "a passphrase\n").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_skybench"))
        .arg("serve")
        .arg(&scene)
        .arg("--mavlink-signing-key")
        .arg(&good)
        .output()
        .expect("run skybench");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs --mavlink"));
    let _ = std::fs::remove_dir_all(&dir);
}
