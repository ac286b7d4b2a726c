//! A mission's pictures as it runs: the final picture (`--picture PATH`) and, every S simulated
//! seconds, numbered PNG frames `PREFIX-0001.png`, `PREFIX-0002.png`, ... (`--picture-every S`,
//! PREFIX being the picture's path without its extension). Frame 1 is at t = 0, frame k at the
//! first control cycle at or after (k - 1)·S, and one last frame shows the end.

use std::path::{Path, PathBuf};

use rota_firmware::plan::MarkerKind;

use super::{
    write_picture, Caption, Format, MapRaster, PictureError, PictureInput, MAX_FRAME_PERIOD_S,
    MIN_FRAME_PERIOD_S,
};
use crate::metrics::gps_goal;
use crate::runner::{MissionObserver, Snapshot};
use crate::world::World;

/// Most frames a mission writes (four-digit names).
pub const MAX_FRAMES: u32 = 9999;

/// Where and how often frames are written.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSpec {
    /// Simulated seconds between frames.
    pub every_s: f64,
    /// Frame `k` is `{prefix}-{k:04}.png`.
    pub prefix: PathBuf,
}

impl FrameSpec {
    /// `--picture-every S` with the frames named after `picture` (which must be given).
    pub fn parse(every_s: &str, picture: Option<&Path>) -> Result<FrameSpec, PictureError> {
        let every = every_s
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|s| (MIN_FRAME_PERIOD_S..=MAX_FRAME_PERIOD_S).contains(s))
            .ok_or_else(|| PictureError::Period(every_s.to_string()))?;
        let picture = picture.ok_or(PictureError::FramesNeedPicture)?;
        Format::of(picture)?;
        Ok(FrameSpec {
            every_s: every,
            prefix: picture.with_extension(""),
        })
    }
}

/// The path of frame `k` (1-based) under `prefix`.
pub fn frame_path(prefix: &Path, k: u32) -> PathBuf {
    let mut name = prefix.as_os_str().to_owned();
    name.push(format!("-{k:04}.png"));
    PathBuf::from(name)
}

/// What [`MissionPictures::finish`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct PicturesWritten {
    /// The final picture, if one was asked for.
    pub picture: Option<PathBuf>,
    /// Frames written, in order.
    pub frames: Vec<PathBuf>,
}

/// Writes a mission's pictures as a [`MissionObserver`] of `run_mission_observed`.
pub struct MissionPictures<'w> {
    world: &'w World,
    caption: Caption,
    start: (f64, f64),
    goal: (f64, f64),
    picture: Option<PathBuf>,
    frames: Option<FrameSpec>,
    written: Vec<PathBuf>,
    picture_written: bool,
    error: Option<PictureError>,
}

impl<'w> MissionPictures<'w> {
    /// Pictures of a mission in `world` from `start` to `goal` (metres); `caption`'s outcome,
    /// time and frame are filled in as it runs. Refuses bad file names and creates the pictures'
    /// directories now, before the mission runs.
    pub fn new(
        world: &'w World,
        caption: Caption,
        start: (f64, f64),
        goal: (f64, f64),
        picture: Option<PathBuf>,
        frames: Option<FrameSpec>,
    ) -> Result<Self, PictureError> {
        let mut dirs = Vec::new();
        if let Some(p) = &picture {
            Format::of(p)?;
            dirs.push(p.clone());
        }
        if let Some(f) = &frames {
            dirs.push(frame_path(&f.prefix, 1));
        }
        for p in dirs {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| PictureError::Io(dir.to_path_buf(), e))?;
            }
        }
        Ok(MissionPictures {
            world,
            caption,
            start,
            goal,
            picture,
            frames,
            written: Vec::new(),
            picture_written: false,
            error: None,
        })
    }

    /// The first error, or what was written.
    pub fn finish(self) -> Result<PicturesWritten, PictureError> {
        match self.error {
            Some(e) => Err(e),
            None => Ok(PicturesWritten {
                picture: self.picture.filter(|_| self.picture_written),
                frames: self.written,
            }),
        }
    }

    fn draw(&self, s: &Snapshot<'_>, path: &Path, frame: Option<u32>) -> Result<(), PictureError> {
        let pick = |k: MarkerKind| -> Vec<(f64, f64)> {
            s.markers
                .iter()
                .filter(|(_, m)| *m == k)
                .map(|(p, _)| *p)
                .collect()
        };
        let map = MapRaster::from_grid(s.grid);
        let occupied = map.occupied_centres();
        let caption = Caption {
            outcome: s.outcome.map(|o| o.name().to_string()),
            sim_time_s: s.t_s,
            frame,
            ..self.caption.clone()
        };
        let title = caption.lines();
        let offset = super::drawn_offset(s.frame_offset);
        let input = PictureInput {
            world: self.world,
            map: Some(&map),
            map_occupied: &occupied,
            map_cell_m: map.cell_m,
            trajectory: s.trajectory,
            waypoints: &pick(MarkerKind::Waypoint),
            tree_nodes: &pick(MarkerKind::TreeNode),
            dead_nodes: &pick(MarkerKind::DeadNode),
            start: self.start,
            goal: self.goal,
            // The firmware aims at the goal's numbers in its own frame.
            gps_goal: offset.map(|f| gps_goal(f, self.goal)),
            firmware_frame: offset,
            footprint_at_end: Some(s.pose),
            title: &title,
        };
        write_picture(path, &input)
    }

    fn frame(&mut self, s: &Snapshot<'_>) {
        let Some(spec) = &self.frames else { return };
        let k = self.written.len() as u32 + 1;
        if k > MAX_FRAMES {
            self.error = Some(PictureError::TooManyFrames(MAX_FRAMES));
            return;
        }
        let path = frame_path(&spec.prefix, k);
        match self.draw(s, &path, Some(k)) {
            Ok(()) => self.written.push(path),
            Err(e) => self.error = Some(e),
        }
    }
}

impl MissionObserver for MissionPictures<'_> {
    fn period_us(&self) -> Option<u64> {
        self.frames
            .as_ref()
            .map(|f| (f.every_s * 1e6).round().max(1.0) as u64)
    }

    fn observe(&mut self, s: &Snapshot<'_>) {
        // After a failure, nothing more: the first error is the one to report.
        if self.error.is_some() {
            return;
        }
        self.frame(s);
        if s.outcome.is_none() || self.error.is_some() {
            return;
        }
        if let Some(p) = self.picture.clone() {
            match self.draw(s, &p, None) {
                Ok(()) => self.picture_written = true,
                Err(e) => self.error = Some(e),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_names_are_numbered_after_the_picture() {
        let f = FrameSpec::parse("2.5", Some(Path::new("out/thesis-simple.png"))).unwrap();
        assert_eq!(f.every_s, 2.5);
        assert_eq!(
            frame_path(&f.prefix, 7),
            PathBuf::from("out/thesis-simple-0007.png")
        );
        for bad in ["0", "-1", "nan", "inf", "1e9", "", "x", "0.001"] {
            assert!(
                matches!(
                    FrameSpec::parse(bad, Some(Path::new("a.png"))),
                    Err(PictureError::Period(_))
                ),
                "{bad}"
            );
        }
        assert!(matches!(
            FrameSpec::parse("1", None),
            Err(PictureError::FramesNeedPicture)
        ));
        assert!(matches!(
            FrameSpec::parse("1", Some(Path::new("a.gif"))),
            Err(PictureError::Format(_))
        ));
    }
}
