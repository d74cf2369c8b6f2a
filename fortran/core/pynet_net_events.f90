!> The model's events between steps: the triggers (their event functions
!> and the release of the nodes they hold) and the release of stowed nodes
!> that a taut element pulls out of the canister.
module pynet_net_events
   use pynet_kinds, only : dp
   use pynet_mesh, only : hold_free, hold_stowed
   use pynet_net_data, only : net_data, share_air, mark_out_of_canister, length_of, node_position, &
      & set_node_velocity
   implicit none
   private
   public :: trigger_value, fire_trigger, release_pulled

contains

   !> event function of trigger k: distance travelled along the axis minus the
   !> firing distance [m]; it crosses zero upwards when the trigger fires
   pure function trigger_value(self, k, y) result(value)
      !> the model
      class(net_data), intent(in) :: self
      !> the trigger
      integer, intent(in) :: k
      !> state
      real(dp), intent(in) :: y(:)
      real(dp) :: value
      integer :: i

      i = self%trigger(k)%node
      value = dot_product(self%trigger(k)%axis, node_position(self%n_node, y, i) - self%trigger_origin(:, k)) &
         & - self%trigger(k)%distance
   end function trigger_value

   !> release the nodes held by trigger k: their velocity is set (not added);
   !> the kinetic energy this gives (held nodes are at rest) is booked as input
   pure subroutine fire_trigger(self, k, y)
      !> the model
      class(net_data), intent(inout) :: self
      !> the trigger
      integer, intent(in) :: k
      !> state, the released nodes' velocities set
      real(dp), intent(inout) :: y(:)
      real(dp) :: v(3)
      integer :: i, n

      n = self%n_node
      do i = 1, n
         if (self%hold_group(i) == k) then
            self%hold_group(i) = hold_free
            self%inverse_mass_free(i) = 1.0_dp/self%node_mass(i)
            v = self%release_velocity(:, i)
            self%released_energy = self%released_energy + 0.5_dp*self%node_mass(i)*dot_product(v, v)
            call set_node_velocity(n, y, i, v)
         end if
      end do
   end subroutine fire_trigger
   !> end the canister's support of every stowed node that a taut element now
   !> pulls; the number released. Stowed nodes are free from t = 0, but the
   !> canister cancels their body force (gravity) until they are pulled, so the
   !> net leaves the canister only when pulled. Called between steps: a release
   !> is a latch (a node once out stays out), applied at the end of the step
   !> in which its element went taut; the error is one step of gravity.
   function release_pulled(self, y) result(released)
      !> the model
      class(net_data), intent(inout) :: self
      !> state
      real(dp), intent(in) :: y(:)
      integer :: released
      integer :: e, k, node(2)
      real(dp) :: axis(3)

      released = 0
      if (self%n_stowed == 0) return
      do e = 1, self%n_element
         node = self%element_node(:, e)
         if (self%hold_group(node(1)) /= hold_stowed .and. self%hold_group(node(2)) /= hold_stowed) cycle
         axis = node_position(self%n_node, y, node(2)) - node_position(self%n_node, y, node(1))
         if (length_of(axis) <= self%rest_length(e)) cycle
         do k = 1, 2
            if (self%hold_group(node(k)) == hold_stowed) then
               self%hold_group(node(k)) = hold_free
               self%support(node(k)) = 1.0_dp
               released = released + 1
            end if
         end do
      end do
      self%n_stowed = self%n_stowed - released
      if (released > 0) call share_air(self)
      if (released > 0 .and. (self%has_contact .or. self%watches_crossings)) call mark_out_of_canister(self)
      if (released > 0 .and. self%has_contact) call self%contact%set_active(self%element_out)
      if (released > 0 .and. self%watches_crossings) call self%crossings%set_active(self%element_out)
   end function release_pulled
end module pynet_net_events
