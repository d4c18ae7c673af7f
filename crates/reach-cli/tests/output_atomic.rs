//! `output::atomic`: a file appears under its final name only when committed.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use reach_cli::output::{AtomicFile, FileSet, OutputError, write_atomic};

/// A fresh, empty directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("output_atomic_{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn dropped_without_commit_leaves_nothing() {
    let dir = scratch("drop");
    let path = dir.join("truth.csv");
    {
        let mut f = AtomicFile::create(&path).unwrap();
        f.write_all(b"t,head_x\n0,1\n").unwrap();
        f.flush().unwrap();
        assert!(f.temp_path().exists(), "data goes to a temporary file");
        assert_ne!(f.temp_path(), path.as_path());
        assert_eq!(
            f.temp_path().parent(),
            path.parent(),
            "temporary file is a sibling"
        );
        assert!(!path.exists(), "final name must not exist before commit");
    }
    assert!(!path.exists());
    assert!(entries(&dir).is_empty(), "left behind: {:?}", entries(&dir));
}

#[test]
fn commit_publishes_the_content() {
    let dir = scratch("commit");
    let path = dir.join("estimate.csv");
    let mut f = AtomicFile::create(&path).unwrap();
    assert_eq!(f.path(), path.as_path());
    f.write_all(b"t,health_hat_1\n").unwrap();
    writeln!(f, "{},{}", 0.001, 0.5).unwrap();
    let temp = f.temp_path().to_path_buf();
    f.commit().unwrap();
    assert_eq!(
        fs::read_to_string(&path).unwrap(),
        "t,health_hat_1\n0.001,0.5\n"
    );
    assert!(!temp.exists());
    assert_eq!(entries(&dir), vec!["estimate.csv".to_string()]);
}

#[test]
fn an_existing_file_is_replaced_only_on_commit() {
    let dir = scratch("replace");
    let path = dir.join("summary.json");
    fs::write(&path, "old").unwrap();
    let mut f = AtomicFile::create(&path).unwrap();
    f.write_all(b"new").unwrap();
    f.flush().unwrap();
    assert_eq!(fs::read_to_string(&path).unwrap(), "old");
    f.commit().unwrap();
    assert_eq!(fs::read_to_string(&path).unwrap(), "new");

    // An abandoned rewrite keeps the previous complete file.
    let mut g = AtomicFile::create(&path).unwrap();
    g.write_all(b"half").unwrap();
    drop(g);
    assert_eq!(fs::read_to_string(&path).unwrap(), "new");
    assert_eq!(entries(&dir), vec!["summary.json".to_string()]);
}

#[test]
fn concurrent_writers_of_one_name_do_not_collide() {
    let dir = scratch("concurrent");
    let path = dir.join("runs.csv");
    let mut a = AtomicFile::create(&path).unwrap();
    let mut b = AtomicFile::create(&path).unwrap();
    assert_ne!(a.temp_path(), b.temp_path());
    a.write_all(b"a").unwrap();
    b.write_all(b"b").unwrap();
    a.commit().unwrap();
    b.commit().unwrap();
    assert_eq!(fs::read_to_string(&path).unwrap(), "b");
    assert_eq!(entries(&dir), vec!["runs.csv".to_string()]);
}

#[test]
fn seek_and_overwrite_before_commit() {
    use std::io::{Seek, SeekFrom};
    let dir = scratch("seek");
    let path = dir.join("run.bin");
    let mut f = AtomicFile::create(&path).unwrap();
    f.write_all(b"0123456789").unwrap();
    assert_eq!(f.seek(SeekFrom::Start(2)).unwrap(), 2);
    f.write_all(b"ab").unwrap();
    assert_eq!(f.stream_position().unwrap(), 4);
    f.seek(SeekFrom::End(0)).unwrap();
    f.write_all(b"!").unwrap();
    f.commit().unwrap();
    assert_eq!(fs::read(&path).unwrap(), b"01ab456789!");
}

#[test]
fn write_atomic_writes_whole_files() {
    let dir = scratch("write_atomic");
    let path = dir.join("metrics.csv");
    write_atomic(&path, b"actuator,rms\n").unwrap();
    assert_eq!(fs::read(&path).unwrap(), b"actuator,rms\n");
    assert_eq!(entries(&dir), vec!["metrics.csv".to_string()]);
}

#[test]
fn errors_name_the_path() {
    let dir = scratch("errors");
    let path = dir.join("missing-dir").join("truth.csv");
    let err = AtomicFile::create(&path).unwrap_err();
    assert!(matches!(err, OutputError::Io { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains("missing-dir"),
        "error does not name the path: {text}"
    );
    assert!(
        text.contains("truth.csv"),
        "error does not name the path: {text}"
    );

    let err = write_atomic(&path, b"x").unwrap_err();
    assert!(err.to_string().contains("truth.csv"));
}

/// A commit whose rename fails (the final name is taken by a directory) removes its temporary:
/// the sweep of 2026-12-23 found `.truth.csv.tmp-*` left behind by `reach simulate`.
#[test]
fn a_failed_commit_leaves_no_temporary() {
    let dir = scratch("failed_commit");
    fs::create_dir(dir.join("taken.csv")).unwrap();
    fs::write(dir.join("taken.csv").join("inside"), b"x").unwrap();
    let mut f = AtomicFile::create(dir.join("taken.csv")).unwrap();
    f.write_all(b"a,b\n").unwrap();
    assert!(f.commit().is_err());
    assert_eq!(entries(&dir), ["taken.csv"]);
    assert!(write_atomic(dir.join("taken.csv"), b"a,b\n").is_err());
    assert_eq!(entries(&dir), ["taken.csv"]);
}

/// An earlier run's files: three outputs and one the new run leaves out (stale).
fn earlier_run(dir: &Path) -> Vec<(String, Vec<u8>)> {
    for name in ["a.csv", "b.csv", "c.csv", "stale.svg"] {
        fs::write(dir.join(name), format!("old {name}\n")).unwrap();
    }
    contents(dir)
}

/// Every file of `dir` with its bytes, by name.
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    entries(dir)
        .into_iter()
        .map(|n| {
            let bytes = fs::read(dir.join(&n)).unwrap();
            (n, bytes)
        })
        .collect()
}

/// A set publishes every file at once and removes the files given to it only then.
#[test]
fn a_file_set_publishes_all_its_files_and_removals_together() {
    let dir = scratch("set_ok");
    earlier_run(&dir);
    let set = FileSet::begin();
    for name in ["a.csv", "b.csv", "c.csv"] {
        write_atomic(dir.join(name), format!("new {name}\n").as_bytes()).unwrap();
        assert_eq!(
            fs::read_to_string(dir.join(name)).unwrap(),
            format!("old {name}\n"),
            "published before the set"
        );
    }
    set.remove(dir.join("stale.svg"));
    set.remove(dir.join("never-there.svg"));
    set.commit().unwrap();
    assert_eq!(entries(&dir), ["a.csv", "b.csv", "c.csv"]);
    for name in ["a.csv", "b.csv", "c.csv"] {
        assert_eq!(
            fs::read_to_string(dir.join(name)).unwrap(),
            format!("new {name}\n")
        );
    }
}

/// A set whose last rename fails (its temporary gone) takes back the renames before it and puts
/// every earlier file back, byte for byte, the stale one too; nothing else is left, and the
/// error names the file. A set dropped on an error before its commit publishes nothing.
#[test]
fn a_file_set_that_fails_part_way_leaves_the_earlier_files_as_they_were() {
    let dir = scratch("set_rename_fails");
    let before = earlier_run(&dir);
    let set = FileSet::begin();
    write_atomic(dir.join("a.csv"), b"new a\n").unwrap();
    write_atomic(dir.join("b.csv"), b"new b\n").unwrap();
    let mut c = AtomicFile::create(dir.join("c.csv")).unwrap();
    c.write_all(b"new c\n").unwrap();
    let temp = c.temp_path().to_path_buf();
    c.commit().unwrap();
    assert!(
        temp.exists(),
        "the set keeps the temporary until its commit"
    );
    fs::remove_file(&temp).unwrap();
    set.remove(dir.join("stale.svg"));
    let err = set.commit().unwrap_err();
    assert!(err.to_string().contains("c.csv"), "{err}");
    assert_eq!(contents(&dir), before);

    let dir = scratch("set_dropped");
    let before = earlier_run(&dir);
    {
        let _set = FileSet::begin();
        write_atomic(dir.join("a.csv"), b"new a\n").unwrap();
        write_atomic(dir.join("new.csv"), b"new\n").unwrap();
    }
    assert_eq!(contents(&dir), before);
    // The thread has no set open any more: a write now is published at once.
    write_atomic(dir.join("a.csv"), b"new a\n").unwrap();
    assert_eq!(fs::read(dir.join("a.csv")).unwrap(), b"new a\n");
}

/// A directory where one of the set's files goes fails the set before any file is renamed,
/// and the files already moved aside come back.
#[test]
fn a_file_set_blocked_by_a_directory_leaves_the_earlier_files_as_they_were() {
    let dir = scratch("set_dir");
    let before = earlier_run(&dir);
    let set = FileSet::begin();
    write_atomic(dir.join("a.csv"), b"new a\n").unwrap();
    let mut late = AtomicFile::create(dir.join("late.csv")).unwrap();
    late.write_all(b"late\n").unwrap();
    late.commit().unwrap();
    // Made after the file was written, as another process could.
    fs::create_dir(dir.join("late.csv")).unwrap();
    fs::write(dir.join("late.csv").join("inside"), b"x").unwrap();
    set.remove(dir.join("stale.svg"));
    let err = set.commit().unwrap_err();
    assert!(err.to_string().contains("late.csv"), "{err}");
    fs::remove_dir_all(dir.join("late.csv")).unwrap();
    assert_eq!(contents(&dir), before);
}
