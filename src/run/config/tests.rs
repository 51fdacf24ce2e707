use super::*;
use crate::learn::{Init, Loss};

fn resolve(file: Option<&str>, sets: &[&str]) -> Result<RunConfig, ConfigError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.toml");
    if let Some(text) = file {
        std::fs::write(&path, text).unwrap();
    }
    Settings {
        preset: None,
        file: file.map(|_| path),
        overrides: sets
            .iter()
            .map(|s| Override::parse(s))
            .collect::<Result<_, _>>()?,
    }
    .resolve()
}

#[test]
fn no_settings_are_the_defaults_and_the_defaults_are_the_papers() {
    let cfg = resolve(None, &[]).unwrap();
    assert_eq!(cfg, RunConfig::default());
    assert_eq!(cfg.learner, Learner::Dqn);
    assert_eq!(cfg.dqn.bank.hidden, vec![64, 64]);
}

#[test]
fn the_task_set_and_the_learner_follow_the_world_unless_named() {
    let craft = resolve(None, &[]).unwrap();
    assert_eq!(
        (craft.tasks, craft.learner),
        ("sequence".into(), Learner::Dqn)
    );
    let zones = resolve(Some("world = \"zones\"\n"), &[]).unwrap();
    assert_eq!(
        (zones.tasks, zones.learner),
        ("zones-train".into(), Learner::Sac)
    );
    let named = resolve(
        Some("world = \"zones\"\n"),
        &["tasks=\"zones-avoidance\"", "learner=\"dqn\""],
    )
    .unwrap();
    assert_eq!(
        (named.tasks, named.learner),
        ("zones-avoidance".into(), Learner::Dqn)
    );
    let back = resolve(Some("world = \"craft\"\n"), &["world=\"zones\""]).unwrap();
    assert_eq!(back.learner, Learner::Sac);
}

#[test]
fn the_letter_world_brings_its_tasks_learner_and_random_layouts() {
    let letter = resolve(Some("world = \"letter\"\n"), &[]).unwrap();
    assert_eq!(
        (letter.tasks.clone(), letter.learner, letter.map.as_str()),
        ("letter-train-pairs".into(), Learner::SharedDqn, "random")
    );
    let fixed = resolve(Some("world = \"letter\"\nmap = \"random:3\"\n"), &[]).unwrap();
    assert_eq!(fixed.map, "random:3");
    // The zones world draws a new layout every episode too; the craft world keeps
    // map 0.
    assert_eq!(
        resolve(Some("world = \"zones\"\n"), &[]).unwrap().map,
        "random"
    );
    assert_eq!(resolve(None, &[]).unwrap().map, "0");
    // The written settings read back to the same run.
    let text = letter.to_toml();
    assert!(text.contains("world = \"letter\""), "{text}");
    assert_eq!(toml::from_str::<RunConfig>(&text).unwrap(), letter);
}

#[test]
fn the_written_config_reads_back_to_itself() {
    let mut cfg = RunConfig::default();
    cfg.dqn.bank.lr = 3e-4;
    cfg.tabular.alpha = 0.1;
    let text = cfg.to_toml();
    assert!(text.contains("lr = 0.0003\n"), "{text}");
    assert!(text.contains("alpha = 0.1\n"), "{text}");
    assert_eq!(text.matches("gamma").count(), 1, "{text}");
    assert_eq!(text.matches("threads").count(), 1, "{text}");
    assert_eq!(text.matches("batch").count(), 1, "{text}");
    assert_eq!(resolve(Some(&text), &[]).unwrap(), cfg);
}

#[test]
fn set_takes_every_kind_of_value() {
    let cfg = resolve(
        Some("[train]\nsteps = 5\n"),
        &[
            "dqn.bank.hidden=[64,64,64]",
            "dqn.bank.lr=1e-3",
            "train.steps=7",
            "tasks=interleaving",
            "map=3",
            "algo=\"hrl-l\"",
            "dqn.bank.init=truncated-normal",
            "dqn.bank.loss=sum",
            "train.epsilon.steps=10",
            "slip=0.1",
        ],
    )
    .unwrap();
    assert_eq!(cfg.dqn.bank.hidden, vec![64, 64, 64]);
    assert_eq!(cfg.dqn.bank.lr, 1e-3);
    assert_eq!(cfg.train.steps, 7, "--set comes after the file");
    assert_eq!(cfg.tasks, "interleaving".into());
    assert_eq!(cfg.map, "3");
    assert_eq!(cfg.algo, Algo::HrlL);
    assert_eq!(cfg.dqn.bank.init, Init::TruncatedNormal);
    assert_eq!(cfg.dqn.bank.loss, Loss::Sum);
    assert_eq!(cfg.train.epsilon.steps, 10);
    assert_eq!(cfg.slip, 0.1);
}

#[test]
fn an_unknown_key_names_the_key_the_file_and_the_valid_keys() {
    let e = resolve(Some("[dqn.bank]\nlrr = 0.1\n"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("run.toml"), "{e}");
    assert!(e.contains("dqn.bank.lrr"), "{e}");
    assert!(e.contains("`lr`") && e.contains("`hidden`"), "{e}");
    let e = resolve(None, &["train.stepz=3"]).unwrap_err().to_string();
    assert!(
        e.starts_with("--set train.stepz=3: `train.stepz`: unknown field"),
        "{e}"
    );
    assert!(e.contains("`steps`"), "{e}");
}

#[test]
fn a_value_of_the_wrong_type_names_the_key() {
    let e = resolve(Some("[train]\nsteps = \"many\"\n"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("run.toml") && e.contains("train.steps"), "{e}");
    let e = resolve(None, &["dqn.bank.hidden=64"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("dqn.bank.hidden"), "{e}");
    let e = resolve(None, &["train=3", "train.steps=4"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("`train`"), "{e}");
}

#[test]
fn bad_files_and_bad_sets_are_errors() {
    let e = resolve(Some("[train\n"), &[]).unwrap_err().to_string();
    assert!(e.contains("not valid TOML") && e.contains("line 1"), "{e}");
    assert!(Override::parse("steps").is_err());
    assert!(Override::parse("=3").is_err());
    assert!(Override::parse("a..b=3").is_err());
    let e = Settings::from_file(Path::new("/no/such.toml"))
        .resolve()
        .unwrap_err()
        .to_string();
    assert!(e.contains("/no/such.toml"), "{e}");
    let e = resolve(None, &["train.steps=0"]).unwrap_err().to_string();
    assert_eq!(e, "`train.steps` must be at least 1");
}

#[test]
fn arrivals_take_a_task_set_or_formulas_and_must_come_in_order() {
    use crate::algo::{Arrival, Tasks};
    let file =
        "init_from = \"runs/seq\"\n\n[[train.arrivals]]\nstep = 10\ntasks = \"interleaving\"\n\n\
                [[train.arrivals]]\nstep = 20\ntasks = [\"F got_wood  # wood\"]\n";
    let cfg = resolve(Some(file), &[]).unwrap();
    assert_eq!(cfg.init_from.as_deref(), Some("runs/seq"));
    assert_eq!(
        cfg.train.arrivals,
        [
            Arrival {
                step: 10,
                tasks: Tasks::Set("interleaving".into())
            },
            Arrival {
                step: 20,
                tasks: Tasks::Formulas(vec!["F got_wood  # wood".into()])
            },
        ]
    );
    assert_eq!(resolve(Some(&cfg.to_toml()), &[]).unwrap(), cfg);
    let e = resolve(Some(&file.replace("step = 20", "step = 5")), &[])
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("`train.arrivals` steps must increase"), "{e}");
    let e = resolve(Some(file), &["algo=hrl-e"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("lpopl"), "{e}");
    let e = resolve(Some("[[train.arrivals]]\nstep = 3\ntaks = \"x\"\n"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("taks"), "{e}");
    // No arrivals, no warm start: config.toml has neither key.
    let text = RunConfig::default().to_toml();
    assert!(
        !text.contains("arrivals") && !text.contains("init_from"),
        "{text}"
    );
}

#[test]
fn the_public_code_preset_sets_its_network() {
    let cfg = Settings {
        preset: Some(Preset::PublicCode),
        ..Settings::default()
    }
    .resolve()
    .unwrap();
    let b = &cfg.dqn.bank;
    assert_eq!(b.hidden, vec![64, 64, 64]);
    assert_eq!(
        (b.init, b.init_sigma, b.init_bias),
        (Init::TruncatedNormal, 0.1, 0.1)
    );
    assert_eq!(b.loss, Loss::Sum);
    assert_eq!(cfg.dqn.feature_divisor, 1.0);
    let d = differences(&RunConfig::default(), &cfg);
    assert_eq!(d.len(), 5, "{d:?}");
    assert!(
        d.contains(&"dqn.bank.loss: \"mean\" → \"sum\"".to_string()),
        "{d:?}"
    );
}

#[test]
fn the_zones_observation_is_written_only_when_set_and_checked_against_the_map() {
    let zones = resolve(Some("world = \"zones\"\n"), &[]).unwrap();
    assert_eq!(zones.zones.observation, None);
    assert!(!zones.to_toml().contains("[zones]"), "{}", zones.to_toml());
    let random = resolve(
        Some("world = \"zones\"\nmap = \"random\"\n"),
        &["zones.observation=\"lidar\""],
    )
    .unwrap();
    assert_eq!(random.zones.observation, Some(Observation::Lidar));
    let text = random.to_toml();
    assert!(
        text.contains("[zones]\nobservation = \"lidar\"\n"),
        "{text}"
    );
    assert_eq!(resolve(Some(&text), &[]).unwrap(), random);
    let e = resolve(
        Some("world = \"zones\"\nmap = \"random\"\n[zones]\nobservation = \"layout\"\n"),
        &[],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("`zones.observation` = \"layout\" lists"),
        "{e}"
    );
    assert!(e.contains("use \"sorted\" or \"lidar\""), "{e}");
    // On a fixed layout any observation goes.
    let fixed = resolve(
        Some("world = \"zones\"\nmap = \"0\"\n"),
        &["zones.observation=\"layout\""],
    );
    assert!(fixed.is_ok());
    let e = resolve(None, &["zones.observation=\"radar\""])
        .unwrap_err()
        .to_string();
    assert!(e.contains("zones.observation"), "{e}");
    assert!(e.contains("`layout`, `sorted`, `lidar`"), "{e}");
}
