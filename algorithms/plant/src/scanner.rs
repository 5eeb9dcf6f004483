//! A simulated 2D range scanner (a small lidar): rays cast from the true pose into the world.

use crate::GaussianNoise;
use kinematics::Pose2;
use world::{Point2, Ray, SensorSettings, World, MAX_BEAMS};

/// One scan: a range per beam, beam `i` at [`SensorSettings::beam_angle_rad`]`(i)` from the
/// heading. A beam that meets nothing within `range_max_m` has no return: its range is
/// `f64::INFINITY` (test with `is_finite`). Returned ranges carry the noise and are clamped
/// to `[0, range_max_m]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    n_beams: usize,
    ranges_m: [f64; MAX_BEAMS],
    /// The pose the scan was taken from.
    pub pose: Pose2,
}

impl Scan {
    fn empty() -> Self {
        Self {
            n_beams: 0,
            ranges_m: [f64::INFINITY; MAX_BEAMS],
            pose: Pose2::default(),
        }
    }

    /// The ranges of the scan's beams, in beam order.
    pub fn ranges_m(&self) -> &[f64] {
        &self.ranges_m[..self.n_beams]
    }

    /// How many beams returned something.
    pub fn returns(&self) -> usize {
        self.ranges_m().iter().filter(|r| r.is_finite()).count()
    }
}

/// The scanner: its settings, its noise and its last scan. Scanning allocates nothing: the
/// scan is a fixed array of [`MAX_BEAMS`] ranges, reused.
#[derive(Debug, Clone)]
pub struct Scanner {
    settings: SensorSettings,
    noise: GaussianNoise,
    scan: Scan,
}

impl Scanner {
    /// A scanner with these settings (`beams` above [`MAX_BEAMS`] are cut to it; the scenario's
    /// validation refuses them first). The same seed gives the same sequence of scans.
    pub fn new(settings: SensorSettings) -> Self {
        Self {
            settings,
            noise: GaussianNoise::new(settings.seed, settings.noise_std_m),
            scan: Scan::empty(),
        }
    }

    pub fn settings(&self) -> &SensorSettings {
        &self.settings
    }

    /// Scans the world from `pose`: each beam's first hit (ray casting), plus noise.
    pub fn scan(&mut self, pose: Pose2, world: &World) -> &Scan {
        let n = (self.settings.beams as usize).min(MAX_BEAMS);
        let origin = Point2::new(pose.x_m, pose.y_m);
        let range_max_m = self.settings.range_max_m;
        for (i, r) in self.scan.ranges_m[..n].iter_mut().enumerate() {
            let ray = Ray::new(origin, pose.theta_rad + self.settings.beam_angle_rad(i));
            // One draw per beam, hit or not, so a beam's noise does not depend on the others.
            let noise = self.noise.sample();
            *r = match world.ray_cast_m(&ray, range_max_m) {
                Some(t) => (t + noise).clamp(0.0, range_max_m),
                None => f64::INFINITY,
            };
        }
        self.scan.n_beams = n;
        self.scan.pose = pose;
        &self.scan
    }

    /// The last scan (empty before the first).
    pub fn last(&self) -> &Scan {
        &self.scan
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};
    use world::{Circle, Wall};

    fn wall_ahead() -> World {
        World {
            walls: vec![Wall::new(
                Point2::new(2.0, -3.0),
                Point2::new(2.0, 3.0),
                0.1,
            )],
            ..World::default()
        }
    }

    fn quiet(beams: u32) -> SensorSettings {
        SensorSettings {
            beams,
            noise_std_m: 0.0,
            ..SensorSettings::default()
        }
    }

    #[test]
    fn a_wall_at_a_known_distance_gives_that_range() {
        let mut s = Scanner::new(quiet(4));
        let scan = s.scan(Pose2::new(0.5, 0.0, 0.0), &wall_ahead());
        let r = scan.ranges_m();
        assert_eq!(r.len(), 4);
        // Straight ahead: the wall's face at x = 1.95, 1.45 m away.
        assert!((r[0] - 1.45).abs() < 1e-12, "{r:?}");
        // Left, behind and right: nothing within 4 m (the wall ends 3 m up and down).
        assert_eq!(&r[1..], &[f64::INFINITY; 3]);
        assert_eq!(scan.returns(), 1);
        // Turned by 90°: the beam on the right (at -90°, index 3) now sees it.
        let r = s
            .scan(Pose2::new(0.5, 0.0, FRAC_PI_2), &wall_ahead())
            .ranges_m();
        assert!((r[3] - 1.45).abs() < 1e-12, "{r:?}");
        assert!(!r[0].is_finite());
    }

    /// A point obstacle has no extent: a beam aimed exactly at it passes, whatever the
    /// distance or the direction; a circle of any radius on the same beam is seen.
    #[test]
    fn a_point_obstacle_is_invisible_even_on_an_exactly_aligned_beam() {
        let mut s = Scanner::new(quiet(360));
        for (x_m, y_m, beam) in [
            (1.5, 0.0, 0),
            (0.0, 1.5, 90),
            (-2.0, 0.0, 180),
            (0.0, -0.7, 270),
        ] {
            let post = World {
                circles: vec![Circle::new(Point2::new(x_m, y_m), 0.0)],
                ..World::default()
            };
            let r = s.scan(Pose2::default(), &post).ranges_m();
            assert_eq!(
                r[beam],
                f64::INFINITY,
                "beam {beam} at the post ({x_m}, {y_m})"
            );
            assert_eq!(s.last().returns(), 0);
            let disc = World {
                circles: vec![Circle::new(Point2::new(x_m, y_m), 1e-3)],
                ..World::default()
            };
            let r = s.scan(Pose2::default(), &disc).ranges_m();
            let d = x_m.hypot(y_m) - 1e-3;
            assert!(
                (r[beam] - d).abs() < 1e-9,
                "beam {beam}: {} vs {d}",
                r[beam]
            );
        }
    }

    #[test]
    fn beyond_the_range_is_no_return() {
        let mut s = Scanner::new(SensorSettings {
            range_max_m: 1.0,
            ..quiet(1)
        });
        assert_eq!(
            s.scan(Pose2::default(), &wall_ahead()).ranges_m(),
            &[f64::INFINITY]
        );
        assert_eq!(
            s.scan(Pose2::default(), &World::default()).ranges_m(),
            &[f64::INFINITY]
        );
    }

    #[test]
    fn a_narrow_field_of_view_spans_its_edges() {
        let world = World {
            circles: vec![Circle::new(Point2::new(0.0, 1.0), 0.2)],
            ..World::default()
        };
        let mut s = Scanner::new(SensorSettings {
            fov_rad: PI,
            ..quiet(3)
        });
        // Heading -x: the first beam (at -90°, the robot's right) looks at +y, where the
        // circle is; the middle one along -x, the last one at -y.
        let r = s.scan(Pose2::new(0.0, 0.0, PI), &world).ranges_m();
        assert!((r[0] - 0.8).abs() < 1e-12, "{r:?}");
        assert!(!r[1].is_finite() && !r[2].is_finite(), "{r:?}");
    }

    #[test]
    fn noise_is_deterministic_for_a_seed_with_the_set_spread() {
        let settings = SensorSettings {
            beams: 1000,
            fov_rad: 0.2,
            noise_std_m: 0.02,
            seed: 7,
            ..SensorSettings::default()
        };
        let pose = Pose2::new(0.0, 0.0, 0.0);
        let world = wall_ahead();
        let mut a = Scanner::new(settings);
        let mut b = Scanner::new(settings);
        let first = a.scan(pose, &world).clone();
        assert_eq!(&first, b.scan(pose, &world));
        let other = Scanner::new(SensorSettings {
            seed: 8,
            ..settings
        })
        .scan(pose, &world)
        .clone();
        assert_ne!(first, other);
        // Each beam's true range is 1.95 / cos(angle); the errors have the set spread.
        let errors: Vec<f64> = first
            .ranges_m()
            .iter()
            .enumerate()
            .map(|(i, r)| r - 1.95 / settings.beam_angle_rad(i).cos())
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let std =
            (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
        assert!(mean.abs() < 0.003, "{mean}");
        assert!((std - 0.02).abs() < 0.003, "{std}");
    }
}
