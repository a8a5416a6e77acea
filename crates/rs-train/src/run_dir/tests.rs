use super::{MetricsRow, csv_bytes};

#[test]
fn metrics_rows_round_trip_through_csv() {
    let header = String::from_utf8(csv_bytes(&[], true).unwrap()).unwrap();
    assert_eq!(
        header,
        "agent,seed,beta,lr_actor,lr_critic,episode,return,length,mean_certainty_equivalent,critic_loss,actor_loss\n"
    );
    let row = MetricsRow {
        agent: 3,
        seed: 12,
        beta: -0.001,
        lr_actor: 7e-4,
        lr_critic: 1e-3,
        episode: 41,
        episode_return: -200.0,
        length: 200,
        mean_certainty_equivalent: 1e-9,
        critic_loss: 0.1 + 0.2,
        actor_loss: f64::MIN_POSITIVE,
    };
    let mut bytes = csv_bytes(&[], true).unwrap();
    bytes.extend(csv_bytes(&[row.clone(), row.clone()], false).unwrap());
    let back: Vec<MetricsRow> = csv::Reader::from_reader(&bytes[..])
        .deserialize()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(back, vec![row.clone(), row], "every f64 bit survives");
}
