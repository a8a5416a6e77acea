//! Same seed, same backend, same bits — on any CPU. Fixed small runs (Cart-Pole and Acrobot,
//! the mathematics and the published code's variant with its stopping rules, on both CPU
//! backends) whose `metrics.csv` SHA-256 is committed here: a CI run on another machine
//! checks that exptd reproduces there bit for bit (the published code does not: its
//! per-seed outcomes change with the CPU and the torch build). The CPU the hashes were
//! recorded on, and those they have passed on, are in the README.

use crate::common::rs_train;

/// (name, the run's flags, SHA-256 of its `metrics.csv`).
const GOLDEN: [(&str, &str, &str); 6] = [
    (
        "cartpole-ndarray",
        "--env cartpole --beta 0.01,0,-0.01 --seeds 0..2 --episodes 500 --backend ndarray",
        "95337d8d3c7616f79acd70c3e4a2cba3fc0e33a5a3998d9c0bdde1041a444874",
    ),
    (
        "cartpole-flex",
        "--env cartpole --beta 0.01,0,-0.01 --seeds 0..2 --episodes 500 --backend flex",
        "a7f68919a799e4bdad2fa7277f5baee0d1c0f0e600a938cf61bb156891a2490a",
    ),
    (
        "acrobot-ndarray",
        "--env acrobot --beta 0.1,-0.1 --seeds 0..2 --episodes 200 --backend ndarray",
        "afdecdfdd864b2c167238a81305279c2104c20b5c3fd9b4d39c17d4435a3cb3b",
    ),
    (
        "acrobot-flex",
        "--env acrobot --beta 0.1,-0.1 --seeds 0..2 --episodes 200 --backend flex",
        "a11f5c82d1e62b16bee079dba80b17168f33a36fb81bb4879299be0dcccdb99e",
    ),
    (
        "acrobot-authors-ndarray",
        "--env acrobot --variant authors --beta 0.1 --seeds 0..2 --episodes 300 --backend ndarray",
        "92ec2bbf9bdb8241e941a85c7aaf6e6dd784828f01337e406b29f2295296aab3",
    ),
    (
        "acrobot-authors-flex",
        "--env acrobot --variant authors --beta 0.1 --seeds 0..2 --episodes 300 --backend flex",
        "daa33d07e153940672c21cba669d504751d5c008e0ed0385c90dc8932c4845a1",
    ),
];

/// This machine, as the failure message names it: the report's description and whether the
/// fused kernels ran.
fn cpu() -> String {
    let fused = rs_agent::fused::fused_kernels_available();
    format!("{} (fused kernels: {fused})", rs_train::report::machine())
}

#[test]
fn golden_runs_give_the_committed_bits_on_this_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let mut wrong = Vec::new();
    for (name, flags, want) in GOLDEN {
        let out = dir.path().join(name);
        rs_train()
            .args(flags.split(' '))
            .args([
                "--eval-episodes",
                "1",
                "--checkpoint-every",
                "0",
                "--quiet",
                "--out",
            ])
            .arg(&out)
            .assert()
            .success();
        let bytes = std::fs::read(out.join("metrics.csv")).unwrap();
        let got = rs_agent::checkpoint::atomic::digest(&bytes);
        if got != want {
            wrong.push(format!("{name}: metrics.csv {got}, committed {want}"));
        }
    }
    assert!(
        wrong.is_empty(),
        "not the committed bits on {}:\n{}",
        cpu(),
        wrong.join("\n")
    );
}
