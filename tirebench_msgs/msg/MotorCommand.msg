# Armature voltage command, answering one PlantState sample.

std_msgs/Header header          # stamp = bench time of the PlantState answered
uint64 step                     # the PlantState step this command answers
uint64 run_id                   # that PlantState's run_id
float64 voltage                 # commanded armature voltage [V]; the plant clips to +-V_s and refuses non-finite values
uint32 sample_token             # that PlantState's sample_token
uint64 mac                      # authentication code of run_id, step, sample_token and voltage with the run's command key (tirebench_model.command_authentication); 0 without a key
