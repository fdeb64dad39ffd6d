//! Joining the recordings of one run made in parts (a long evaluation runs its episodes in
//! resumable parts) into one MCAP file, message for message.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::Metadata;

use super::mcap_sink::{RecordError, create_writer};

/// Writes every message of `parts` (complete recordings of one run, in order) into `out`, with
/// `metadata` as its one `genswarms` metadata record (the parts' own records describe only
/// their share of the episodes). Writes to a temporary file first, so `out` is either complete
/// or absent. Returns the number of messages.
pub fn concat(
    parts: &[PathBuf],
    out: &Path,
    metadata: BTreeMap<String, String>,
) -> Result<u64, RecordError> {
    let tmp = out.with_extension("mcap.partial");
    let mcap_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RecordError::Mcap { path, source }
    };
    let mut writer = create_writer(&tmp)?;
    writer
        .write_metadata(&Metadata {
            name: "genswarms".into(),
            metadata,
        })
        .map_err(mcap_err(&tmp))?;
    let mut messages = 0u64;
    for part in parts {
        let bytes = std::fs::read(part).map_err(|source| RecordError::Create {
            path: part.clone(),
            source,
        })?;
        for message in mcap::MessageStream::new(&bytes).map_err(mcap_err(part))? {
            writer
                .write(&message.map_err(mcap_err(part))?)
                .map_err(mcap_err(&tmp))?;
            messages += 1;
        }
    }
    writer.finish().map_err(mcap_err(&tmp))?;
    drop(writer);
    std::fs::rename(&tmp, out).map_err(|source| RecordError::Create {
        path: out.to_path_buf(),
        source,
    })?;
    Ok(messages)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::read_recording;

    fn part(path: &Path, episode: u64, offset: f32) {
        let cloud = [[offset, 0.0, 0.0], [offset, 5.0, 0.0]];
        crate::record::write_test_recording(path, episode, 3, |_| cloud.to_vec());
    }

    #[test]
    fn parts_join_into_one_recording_with_every_episode_in_order() {
        let dir = std::env::temp_dir().join(format!("gs-concat-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a.mcap"), dir.join("b.mcap"));
        part(&a, 0, 1.0);
        part(&b, 1, 2.0);
        let out = dir.join("run.mcap");
        let meta = BTreeMap::from([("config_toml".to_string(), "episodes = 2".to_string())]);
        let n = concat(&[a, b], &out, meta).unwrap();
        assert_eq!(n, 12);
        let rec = read_recording(&out).unwrap();
        assert!(!rec.truncated);
        assert_eq!(rec.metadata["config_toml"], "episodes = 2");
        assert_eq!(rec.episodes.len(), 2);
        assert_eq!(rec.episodes[1].episode, 1);
        assert_eq!(rec.episodes[1].frames.len(), 3);
        assert_eq!(rec.episodes[1].frames[2][0][0], 2.0);
        assert!(!dir.join("run.mcap.partial").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
