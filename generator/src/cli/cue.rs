//! `generator cue`: changes what a running realtime show forms next (docs/architecture.md,
//! "Live cues").

use std::path::PathBuf;
use std::time::{Duration, Instant};

use genswarms_common::cli::{EXIT_OK, IpcArgs};
use genswarms_common::config::{BuiltinShape, CategoryField, FieldSource, ShapeField, TargetFile};
use genswarms_common::cue::{CueReply, CueRequest, describe};
use genswarms_common::topic::Topics;
use genswarms_generator::Error;

/// How long the sender waits for the generator's answer.
const ANSWER_WAIT: Duration = Duration::from_secs(10);

/// The flags of `generator cue`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["category", "shape", "target"])))]
pub struct CueArgs {
    #[command(flatten)]
    pub ipc: IpcArgs,
    /// Form a shape of this category next (the show's model must serve it)
    #[arg(long, value_name = "NAME")]
    pub category: Option<String>,
    /// Form a built-in shape next
    #[arg(long, value_enum)]
    pub shape: Option<BuiltinShape>,
    /// Form the points of this file next (.npy [N, 3] or CSV x,y,z, model frame)
    #[arg(long, value_name = "FILE")]
    pub target: Option<PathBuf>,
}

/// Sends the cue and waits for the generator's answer: exit 0 accepted, 1 refused or no
/// answer, 2 bad flags.
pub fn run(a: CueArgs) -> anyhow::Result<u8> {
    let field = if let Some(c) = &a.category {
        FieldSource::Category(CategoryField::named(c))
    } else if let Some(s) = a.shape {
        FieldSource::Shape(ShapeField {
            shape: s,
            ..ShapeField::default()
        })
    } else {
        let path = a.target.clone().expect("clap requires one of the three");
        // The generator reads the file: it must name the same file from there.
        let path = std::fs::canonicalize(&path).map_err(|e| {
            Error::Common(genswarms_common::Error::Io {
                action: "reading the cue's target file",
                path: path.clone(),
                source: e,
            })
        })?;
        FieldSource::Target(TargetFile::new(path))
    };
    let ipc = a.ipc.resolve()?;
    let node = ipc.create_node("cue")?;
    let cues = Topics::new(&ipc).open_cues(&node)?;
    let replies = cues.reply_subscriber()?;
    let requests = cues.request_publisher()?;
    let id = format!(
        "cue-{}-{}",
        std::process::id(),
        genswarms_common::clock::monotonic_ns()
    );
    let request = CueRequest {
        id: id.clone(),
        sender: "generator cue".into(),
        field,
    };
    // The generator polls the cue service whenever a state arrives (every tick of a realtime
    // show): a cue published before its subscriber saw this publisher is not lost to it, as
    // both sides open the service first; still, resend until it answers.
    let started = Instant::now();
    let mut sent_at: Option<Instant> = None;
    loop {
        if sent_at.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            requests.send(&request)?;
            sent_at = Some(Instant::now());
        }
        while let Some(reply) = replies.receive::<CueReply>().unwrap_or(None) {
            if reply.id != id {
                continue;
            }
            if reply.accepted {
                println!("{}", reply.message);
                return Ok(EXIT_OK);
            }
            return Err(Error::Cue(reply.message).into());
        }
        if started.elapsed() >= ANSWER_WAIT {
            return Err(Error::Cue(format!(
                "{}: no generator of run {} answered in {} s (is the show running, in \
                 realtime, with this --run-id and --ipc-root?)",
                describe(&request.field),
                ipc.run_id(),
                ANSWER_WAIT.as_secs()
            ))
            .into());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
