//! `saa map` as a user runs it: the built binary on tiny files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("saa-map-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn saa(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_saa"))
        .args(args)
        .output()
        .expect("run saa")
}

fn write(dir: &Path, name: &str, content: &[u8]) -> String {
    let p = dir.join(name);
    std::fs::write(&p, content).expect("write input");
    p.display().to_string()
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).expect("read output")
}

#[test]
fn csv_is_exact_for_a_known_grid() {
    let dir = tmp_dir("csv");
    let grid = write(&dir, "g.txt", b"#..\n...\n..#\n");
    let out = dir.join("city.csv");
    let o = saa(&[
        "map",
        &grid,
        "--metric",
        "cityblock",
        "--csv",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read(&out), "0,1,2\n1,2,1\n2,1,0\n");

    let out = dir.join("chess.csv");
    let o = saa(&[
        "map",
        &grid,
        "--metric",
        "chessboard",
        "--csv",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success());
    assert_eq!(read(&out), "0,1,2\n1,1,1\n2,1,0\n");

    let grid = write(&dir, "e.txt", b"S..\n#.G\n");
    let out = dir.join("eu.csv");
    let o = saa(&[
        "map",
        &grid,
        "--metric",
        "euclidean",
        "--csv",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success());
    assert_eq!(read(&out), "1,1.4142135,2.236068\n0,1,2\n");

    let out = dir.join("ch.csv");
    let o = saa(&[
        "map",
        &grid,
        "--metric",
        "chamfer",
        "--d1",
        "10",
        "--d2",
        "14",
        "--csv",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success());
    assert_eq!(read(&out), "1,1.4,2.4\n0,1,2\n");
}

#[test]
fn normalize_writes_the_normalised_map() {
    let dir = tmp_dir("norm");
    let grid = write(&dir, "g.txt", b"#....\n");
    let out = dir.join("n.csv");
    let o = saa(&[
        "map",
        &grid,
        "--metric",
        "cityblock",
        "--normalize",
        "--csv",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success());
    assert_eq!(read(&out), "0,0.25,0.5,0.75,1\n");
    let o = saa(&[
        "map",
        &grid,
        "--metric",
        "cityblock",
        "--normalize",
        "--saturation",
        "2",
        "--csv",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success());
    assert_eq!(read(&out), "0,0.5,1,1,1\n");
}

#[test]
fn grid_without_obstacles_writes_inf() {
    let dir = tmp_dir("inf");
    let grid = write(&dir, "g.txt", b"..\n");
    let out = dir.join("d.csv");
    let o = saa(&["map", &grid, "--csv", out.to_str().expect("utf8")]);
    assert!(o.status.success());
    assert_eq!(read(&out), "inf,inf\n");
}

#[test]
fn png_is_written_and_decodes() {
    let dir = tmp_dir("png");
    // A binary PGM (P5) 4 × 2: one black pixel top-left.
    let mut pgm = b"P5\n4 2\n255\n".to_vec();
    pgm.extend_from_slice(&[0, 255, 255, 255, 255, 255, 255, 255]);
    let grid = write(&dir, "g.pgm", &pgm);
    let out = dir.join("map.png");
    let o = saa(&[
        "map",
        &grid,
        "--metric",
        "cityblock",
        "--png",
        out.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = image::open(&out).expect("decodable PNG").into_luma8();
    assert_eq!(img.dimensions(), (4, 2));
    // City-block distances 0 1 2 3 / 1 2 3 4, normalised by the maximum 4.
    let px: Vec<u8> = img.pixels().map(|p| p.0[0]).collect();
    assert_eq!(px, vec![0, 64, 128, 191, 64, 128, 191, 255]);

    // The PNG we wrote reads back as a grid: pixels below 128 (0 and 64) are occupied.
    let csv = dir.join("back.csv");
    let o = saa(&[
        "map",
        out.to_str().expect("utf8"),
        "--metric",
        "chessboard",
        "--csv",
        csv.to_str().expect("utf8"),
    ]);
    assert!(o.status.success());
    assert_eq!(read(&csv), "0,0,1,2\n0,1,1,2\n");
}

#[test]
fn ascii_pgm_input_and_summary() {
    let dir = tmp_dir("summary");
    let grid = write(&dir, "g.pgm", b"P2\n3 1\n255\n255 0 255\n");
    let o = saa(&["map", &grid]);
    assert!(o.status.success());
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("1 rows × 3 cols"), "{stdout}");
    assert!(stdout.contains("occupied cells: 1"), "{stdout}");
    assert!(stdout.contains("max distance: 1 cells"), "{stdout}");
    assert!(stdout.contains("time: "), "{stdout}");
}

fn assert_exit2(o: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains(needle), "expected {needle:?} in: {stderr}");
}

#[test]
fn bad_input_exits_2_naming_the_place() {
    let dir = tmp_dir("bad");
    let missing = dir.join("nope.txt");
    assert_exit2(&saa(&["map", missing.to_str().expect("utf8")]), "nope.txt");

    let unknown = write(&dir, "g.bmp", b"..");
    assert_exit2(&saa(&["map", &unknown]), "unknown grid format");

    let ragged = write(&dir, "ragged.txt", b"...\n..\n");
    assert_exit2(
        &saa(&["map", &ragged]),
        "ragged.txt:2: row has 2 cells, expected 3",
    );

    let badchar = write(&dir, "bad.txt", b"...\n..x\n");
    assert_exit2(&saa(&["map", &badchar]), "bad.txt:2:3: bad character 'x'");

    let badpng = write(&dir, "broken.png", b"not a png");
    assert_exit2(&saa(&["map", &badpng]), "broken.png");

    let ok = write(&dir, "ok.txt", b"#.\n");
    assert_exit2(
        &saa(&["map", &ok, "--metric", "chamfer", "--d1", "3", "--d2", "9"]),
        "D1 = 3, D2 = 9",
    );
    assert_exit2(
        &saa(&[
            "map",
            &ok,
            "--png",
            dir.join("x.png").to_str().expect("utf8"),
            "--saturation=-1",
        ]),
        "saturation",
    );
    let unwritable = dir.join("no-such-dir").join("out.csv");
    assert_exit2(
        &saa(&["map", &ok, "--csv", unwritable.to_str().expect("utf8")]),
        "out.csv",
    );
}
