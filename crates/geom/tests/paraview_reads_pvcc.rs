//! ParaView itself loads the camera files Tessera writes: `pvpython` reads a `.pvcc` from
//! [`Camera::to_pvcc`] with ParaView's own reader (what its "Load Camera" does) into a render
//! view, and the view's camera must be ours exactly. Skipped, with a note, where `pvpython`
//! is not installed (`apt-get install paraview`).

use geom::camera::Camera;
use geom::DVec3;
use std::path::PathBuf;
use std::process::Command;

/// Loads argv[1] into a new render view with vtkSMCameraConfigurationReader and prints the
/// view's camera as JSON.
const LOAD: &str = r#"
import sys, json
from paraview.simple import CreateRenderView
from paraview.modules.vtkRemotingMisc import vtkSMCameraConfigurationReader
view = CreateRenderView()
reader = vtkSMCameraConfigurationReader()
reader.SetRenderViewProxy(view.SMProxy)
if not reader.ReadConfiguration(sys.argv[1]):
    raise SystemExit("ParaView could not read " + sys.argv[1])
get = view.GetPropertyValue
print("CAMERA " + json.dumps({
    "position": list(get("CameraPosition")),
    "focal_point": list(get("CameraFocalPoint")),
    "view_up": list(get("CameraViewUp")),
    "view_angle": get("CameraViewAngle"),
    "parallel_scale": get("CameraParallelScale"),
    "parallel": bool(get("CameraParallelProjection")),
}))
"#;

fn pvpython() -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| PathBuf::from(d).join("pvpython"))
        .find(|p| p.is_file())
}

/// Parses the `CAMERA {json}` line of the script's output.
fn camera_of(stdout: &str) -> Camera {
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("CAMERA "))
        .unwrap_or_else(|| panic!("no CAMERA line in pvpython's output:\n{stdout}"));
    let c: serde_json::Value = serde_json::from_str(line).expect("pvpython's camera line");
    let num = |v: &serde_json::Value| v.as_f64().expect("a number");
    let v3 = |k: &str| DVec3::new(num(&c[k][0]), num(&c[k][1]), num(&c[k][2]));
    Camera {
        position: v3("position"),
        focal_point: v3("focal_point"),
        view_up: v3("view_up"),
        view_angle: num(&c["view_angle"]),
        parallel_scale: num(&c["parallel_scale"]),
        parallel: c["parallel"].as_bool().expect("parallel"),
    }
}

#[test]
fn paraview_loads_the_camera_tessera_saves() {
    let Some(pv) = pvpython() else {
        eprintln!("pvpython is not installed: skipping the ParaView check of .pvcc files");
        return;
    };
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("pvcc");
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("load.py");
    std::fs::write(&script, LOAD).unwrap();
    let cams = [
        Camera {
            position: DVec3::new(0.1 + 0.2, -4.75, 12345.678),
            focal_point: DVec3::new(1.0 / 3.0, 2.0f64.sqrt(), -0.5),
            view_up: DVec3::new(0.0, 0.6, 0.8),
            view_angle: 17.25,
            parallel: false,
            parallel_scale: 2.5,
        },
        Camera {
            parallel: true,
            parallel_scale: 1e-3,
            ..Camera::default()
        },
    ];
    for (i, cam) in cams.iter().enumerate() {
        let file = dir.join(format!("tessera-{i}.pvcc"));
        std::fs::write(&file, cam.to_pvcc()).unwrap();
        let out = Command::new("timeout")
            .args(["-k", "5", "120"])
            .arg(&pv)
            .arg("--force-offscreen-rendering")
            .arg(&script)
            .arg(&file)
            .env("DISPLAY", "")
            .output()
            .expect("run pvpython");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "pvpython failed ({}): {stdout}{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(camera_of(&stdout), *cam, "{}", file.display());
    }
}
