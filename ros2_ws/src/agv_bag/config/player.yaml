# player defaults (docs/bags.md); every key is a field of agv_bag.playback.PlayerConfig.
player:
  ros__parameters:
    bag: ''                    # required: a bag directory
    rate: 1.0
    loop: false
    topics: ['']               # '' = every topic of the bag
    remap: ['']                # e.g. ['cmd_vel:=recorded/cmd_vel']
    start_offset_s: 0.0
    publish_clock: true        # /clock = bag time; the recorded /clock is then not replayed
    clock_period_s: 0.01
    poll_period_s: 0.002
    start_delay_s: 0.5
    wait_for_subscribers: false
    wait_topics: ['']          # '' = every played topic
    wait_timeout_s: 30.0       # then start anyway, naming the topics nobody subscribes
    exit_when_done: true       # the process ends after the last record (not with loop)
    lockstep_topics: ['']      # e.g. ['cmd_vel geometry_msgs/msg/Twist 0.05']: /clock waits for it
    lockstep_timeout_s: 5.0    # wall time a silent participant is waited for, then left out
    diagnostics_period_s: 1.0
