//! The generated blocks of a results document (`docs/results.md`): where they are, how they
//! are rewritten with a fresh evaluation, and how all of them are re-rendered from the JSON kept
//! beside the document.

use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

use genswarms_common::report::RunReport;

use super::render;
use crate::tables::{Table, TablesSummary, io};

/// The default name of a table's generated block.
pub fn block_name(table: Table) -> &'static str {
    match table {
        Table::Methods => "table1",
        Table::Steps => "table2",
    }
}

/// Marker lines around the generated block `name` in a document.
fn markers(name: &str) -> (String, String) {
    (
        format!("<!-- BEGIN generated {name}: generator tables --doc; do not edit by hand -->"),
        format!("<!-- END generated {name} -->"),
    )
}

/// `doc` with the block `name` replaced by `block` (appended when absent).
pub fn with_block(doc: &str, name: &str, block: &str) -> String {
    let (begin, end) = markers(name);
    let fresh = format!("{begin}\n{block}{end}");
    match (doc.find(&begin), doc.find(&end)) {
        (Some(b), Some(e)) if e > b => format!("{}{fresh}{}", &doc[..b], &doc[e + end.len()..]),
        _ => format!("{doc}\n{fresh}\n"),
    }
}

/// The block `name` in `doc`, if present.
pub fn block_of<'d>(doc: &'d str, name: &str) -> Option<&'d str> {
    let (begin, end) = markers(name);
    let b = doc.find(&begin)? + begin.len() + 1;
    let e = doc.find(&end)?;
    (e >= b).then(|| &doc[b..e])
}

/// Rewrites the generated block `name` in the document at `path` with this evaluation, and
/// keeps the JSON it was rendered from next to it (`<doc stem>/<name>/summary.json` and
/// `report.json`), so the block can always be checked against its data. The document is
/// locked while it is read and rewritten, so evaluations that finish together (two lanes of
/// `scripts/regenerate-results.sh`) both keep their blocks.
pub fn update_doc(
    path: &Path,
    name: &str,
    summary: &TablesSummary,
    rows: &[RunReport],
) -> crate::Result<()> {
    let data = path.with_extension("").join(name);
    std::fs::create_dir_all(&data).map_err(|e| io(&data, e))?;
    for (file, json) in [
        ("summary.json", serde_json::to_string_pretty(summary)),
        ("report.json", serde_json::to_string_pretty(rows)),
    ] {
        let p = data.join(file);
        std::fs::write(&p, json.expect("evaluation data serialises")).map_err(|e| io(&p, e))?;
    }
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| io(path, e))?;
    file.lock().map_err(|e| io(path, e))?;
    let mut doc = String::new();
    file.read_to_string(&mut doc).map_err(|e| io(path, e))?;
    let text = with_block(&doc, name, &render(summary, rows));
    file.seek(SeekFrom::Start(0))
        .and_then(|_| file.set_len(0))
        .and_then(|()| file.write_all(text.as_bytes()))
        .map_err(|e| io(path, e))
}

/// Re-renders every generated block of the document at `path` from the JSON stored next to
/// it (after a change to the rendering; no evaluation runs). Returns the blocks rewritten.
pub fn rerender_doc(path: &Path) -> crate::Result<Vec<String>> {
    let mut doc = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
    let data = path.with_extension("");
    let entries = std::fs::read_dir(&data).map_err(|e| io(&data, e))?;
    let mut dirs: Vec<_> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    dirs.sort();
    let mut names = Vec::new();
    for dir in dirs
        .into_iter()
        .filter(|d| d.join("summary.json").is_file())
    {
        let read = |file: &str| -> crate::Result<String> {
            let p = dir.join(file);
            std::fs::read_to_string(&p).map_err(|e| io(&p, e))
        };
        let summary: TablesSummary = serde_json::from_str(&read("summary.json")?)
            .map_err(|e| io(&dir.join("summary.json"), e))?;
        let rows: Vec<RunReport> = serde_json::from_str(&read("report.json")?)
            .map_err(|e| io(&dir.join("report.json"), e))?;
        let name = dir
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        doc = with_block(&doc, &name, &render(&summary, &rows));
        names.push(name);
    }
    std::fs::write(path, doc).map_err(|e| io(path, e))?;
    Ok(names)
}
